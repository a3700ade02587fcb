#include "pipeline/metrics/metrics.h"

#include <Eigen/Geometry>
#include <cmath>
#include <map>

#include "common/check.h"
#include "pipeline/geometry/transform.h"

namespace cotreg {

double metrics_rre_deg(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt) {
  return rotation_error_deg(T_est.topLeftCorner<3, 3>(), T_gt.topLeftCorner<3, 3>());
}

double metrics_rte(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt) {
  return translation_error(T_est.topRightCorner<3, 1>(), T_gt.topRightCorner<3, 1>());
}

double metrics_rmse(PointsCRef source, const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt) {
  if (source.rows() == 0) return 0;
  // T_est p - T_gt p = (R_est - R_gt) p + (t_est - t_gt)
  const Eigen::Matrix3d dR = T_est.topLeftCorner<3, 3>() - T_gt.topLeftCorner<3, 3>();
  const Eigen::Vector3d dt = T_est.topRightCorner<3, 1>() - T_gt.topRightCorner<3, 1>();
  double sse = 0;
  for (Eigen::Index i = 0; i < source.rows(); ++i) sse += (dR * source.row(i).cast<double>().transpose() + dt).squaredNorm();
  return std::sqrt(sse / static_cast<double>(source.rows()));
}

double metrics_3dmatch_error2(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt, const Eigen::Matrix<double, 6, 6>& info) {
  COTREG_CHECK(info(0, 0) > 0, "metrics_3dmatch_error2: information matrix has Sigma(0,0) = " << info(0, 0));
  const Eigen::Matrix4d dT = transform_inverse(T_gt) * T_est;
  Eigen::Quaterniond q(Eigen::Matrix3d(dT.topLeftCorner<3, 3>()));
  if (q.w() < 0) q.coeffs() *= -1;
  Eigen::Matrix<double, 6, 1> xi;
  xi << dT.topRightCorner<3, 1>(), q.x(), q.y(), q.z();
  return xi.dot(info * xi) / info(0, 0);
}

Eigen::Matrix<double, 6, 6> metrics_3dmatch_info_about(const Eigen::Matrix<double, 6, 6>& info,
                                                       const Eigen::Vector3d& origin) {
  // M^-1 = [I, 2 [origin]x; 0, I]
  Eigen::Matrix3d ox;
  ox << 0, -origin.z(), origin.y(), origin.z(), 0, -origin.x(), -origin.y(), origin.x(), 0;
  Eigen::Matrix<double, 6, 6> m_inv = Eigen::Matrix<double, 6, 6>::Identity();
  m_inv.topRightCorner<3, 3>() = 2 * ox;
  return m_inv.transpose() * info * m_inv;
}

double metrics_inlier_ratio(PointsCRef src, PointsCRef tgt, const Eigen::Matrix4d& T_gt, double threshold) {
  COTREG_CHECK(src.rows() == tgt.rows(), "metrics_inlier_ratio: " << src.rows() << " vs " << tgt.rows() << " points");
  if (src.rows() == 0) return 0;
  const Eigen::Matrix3d R = T_gt.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T_gt.topRightCorner<3, 1>();
  int64_t inl = 0;
  for (Eigen::Index i = 0; i < src.rows(); ++i)
    inl += (R * src.row(i).cast<double>().transpose() + t - tgt.row(i).cast<double>().transpose()).norm() < threshold;
  return static_cast<double>(inl) / static_cast<double>(src.rows());
}

bool metrics_kitti_success(double rre_deg, double rte_m) { return rre_deg < 5.0 && rte_m < 2.0; }

namespace {

template <typename Counts, typename Succeeds>
RecallSummary scene_averaged(const std::vector<ThreeDMatchPairOutcome>& pairs, Counts&& counts, Succeeds&& succeeds) {
  RecallSummary out;
  std::map<std::string, std::size_t> where;
  for (const auto& p : pairs) {
    if (!counts(p)) continue;
    auto [it, inserted] = where.emplace(p.scene, out.scenes.size());
    if (inserted) out.scenes.push_back({p.scene});
    SceneRecall& s = out.scenes[it->second];
    ++s.counted;
    s.succeeded += succeeds(p) ? 1 : 0;
  }
  double sum = 0;
  for (auto& s : out.scenes) {
    s.recall = static_cast<double>(s.succeeded) / s.counted;
    sum += s.recall;
    out.counted += s.counted;
    out.succeeded += s.succeeded;
  }
  out.mean_over_scenes = out.scenes.empty() ? 0.0 : sum / static_cast<double>(out.scenes.size());
  return out;
}

}  // namespace

RecallSummary metrics_3dmatch_recall(const std::vector<ThreeDMatchPairOutcome>& pairs) {
  return scene_averaged(
      pairs, [](const ThreeDMatchPairOutcome& p) { return p.has_info && p.source_id - p.target_id > 1; },
      [](const ThreeDMatchPairOutcome& p) { return p.error2 < k3DMatchRecallThreshold2; });
}

RecallSummary metrics_feature_matching_recall(const std::vector<ThreeDMatchPairOutcome>& pairs, double ir_threshold) {
  return scene_averaged(
      pairs, [](const ThreeDMatchPairOutcome&) { return true; },
      [ir_threshold](const ThreeDMatchPairOutcome& p) { return p.inlier_ratio > ir_threshold; });
}

}  // namespace cotreg

namespace cotreg {

PairMetrics metrics_evaluate_pair(PointsCRef source, const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt,
                                  PointsCRef corr_src, PointsCRef corr_tgt, const Eigen::Matrix<double, 6, 6>* info) {
  PairMetrics m;
  m.rre_deg = metrics_rre_deg(T_est, T_gt);
  m.rte_m = metrics_rte(T_est, T_gt);
  m.rmse_m = metrics_rmse(source, T_est, T_gt);
  m.inlier_ratio = metrics_inlier_ratio(corr_src, corr_tgt, T_gt, 0.10);
  m.success_rmse = m.rmse_m < 0.2;
  m.success_kitti = metrics_kitti_success(m.rre_deg, m.rte_m);
  if (info) {
    m.has_info = true;
    m.error2 = metrics_3dmatch_error2(T_est, T_gt, *info);
    m.success_rr = m.error2 < k3DMatchRecallThreshold2;
  }
  return m;
}

PairMetrics metrics_evaluate_pair_about(const Eigen::Vector3d& origin_src,
                                        const Eigen::Vector3d& origin_tgt, PointsCRef source,
                                        const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt,
                                        PointsCRef corr_src, PointsCRef corr_tgt,
                                        const Eigen::Matrix<double, 6, 6>* info) {
  Eigen::Matrix<double, 6, 6> info_local;
  if (info) info_local = metrics_3dmatch_info_about(*info, origin_src);
  return metrics_evaluate_pair(source, T_est, transform_to_local(T_gt, origin_src, origin_tgt),
                               corr_src, corr_tgt, info ? &info_local : nullptr);
}

}  // namespace cotreg
