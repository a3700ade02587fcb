#include "pipeline/registration/kabsch.h"

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "common/check.h"

namespace cotreg {

const char* kabsch_status_name(KabschStatus s) {
  switch (s) {
    case KabschStatus::kOk: return "ok";
    case KabschStatus::kTooFewPoints: return "too_few_points";
    case KabschStatus::kDegenerate: return "degenerate";
    case KabschStatus::kBadInput: return "bad_input";
  }
  return "?";
}

KabschResult kabsch_solve(const Eigen::Vector3d* src, const Eigen::Vector3d* tgt, const double* weights, int n,
                          double degenerate_tol) {
  KabschResult res;
  double wsum = 0;
  int positive = 0;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const double w = weights ? weights[i] : 1.0;
    if (!std::isfinite(w) || w < 0 || !src[i].allFinite() || !tgt[i].allFinite()) return res;  // kBadInput
    if (w > 0) ++positive;
    wsum += w;
    ms += w * src[i];
    mt += w * tgt[i];
  }
  if (positive < 3 || wsum <= 0) {
    res.status = KabschStatus::kTooFewPoints;
    return res;
  }
  ms /= wsum;
  mt /= wsum;
  // H = sum w (t - mt)(s - ms)^T / wsum  (Umeyama's Sigma_xy with x = target, y = source).
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double spread = 0;
  for (int i = 0; i < n; ++i) {
    const double w = weights ? weights[i] : 1.0;
    const Eigen::Vector3d ds = src[i] - ms;
    H.noalias() += w * (tgt[i] - mt) * ds.transpose();
    spread += w * ds.squaredNorm();
  }
  H /= wsum;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  res.singular_ratio = sv(0) > 0 ? sv(1) / sv(0) : 0;
  if (sv(0) <= 1e-300 || spread / wsum <= 1e-300 || res.singular_ratio < degenerate_tol) {
    res.status = KabschStatus::kDegenerate;
    return res;
  }
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;  // reflection fix
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  res.T.setIdentity();
  res.T.topLeftCorner<3, 3>() = R;
  res.T.topRightCorner<3, 1>() = mt - R * ms;
  double err = 0;
  for (int i = 0; i < n; ++i) {
    const double w = weights ? weights[i] : 1.0;
    err += w * (R * src[i] + res.T.topRightCorner<3, 1>() - tgt[i]).squaredNorm();
  }
  res.rmse = std::sqrt(err / wsum);
  res.status = KabschStatus::kOk;
  return res;
}

KabschResult kabsch_solve(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights, double degenerate_tol) {
  if (src.rows() != tgt.rows() || (weights.size() != 0 && weights.size() != src.rows())) return KabschResult{};
  const Eigen::Index n = src.rows();
  std::vector<Eigen::Vector3d> s(n), t(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    s[i] = src.row(i).cast<double>().transpose();
    t[i] = tgt.row(i).cast<double>().transpose();
  }
  return kabsch_solve(s.data(), t.data(), weights.size() ? weights.data() : nullptr, static_cast<int>(n), degenerate_tol);
}

}  // namespace cotreg
