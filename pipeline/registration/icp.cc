#include "pipeline/registration/icp.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/transform.h"

namespace cotreg {
namespace {

// Residual n · (R(aa) p + t - q) for one pair; parameters: angle-axis (3), translation (3).
struct PointToPlaneCost {
  PointToPlaneCost(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& n) : p_(p), q_(q), n_(n) {}
  template <typename T>
  bool operator()(const T* aa, const T* t, T* residual) const {
    const T p[3] = {T(p_.x()), T(p_.y()), T(p_.z())};
    T rp[3];
    ceres::AngleAxisRotatePoint(aa, p, rp);
    residual[0] = T(n_.x()) * (rp[0] + t[0] - T(q_.x())) + T(n_.y()) * (rp[1] + t[1] - T(q_.y())) +
                  T(n_.z()) * (rp[2] + t[2] - T(q_.z()));
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& n) {
    return new ceres::AutoDiffCostFunction<PointToPlaneCost, 1, 3, 3>(new PointToPlaneCost(p, q, n));
  }
  Eigen::Vector3d p_, q_, n_;
};

// Nearest target point per transformed source point: dist2, or -1 when beyond the distance.
void nearest(const PointsF& moved, const KdTree& tree, float d2, std::vector<int32_t>* idx, std::vector<float>* dist2) {
  const Eigen::Index n = moved.rows();
  idx->assign(n, -1);
  dist2->assign(n, -1.0f);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) {
    int32_t j;
    float dd;
    if (tree.knn_query(moved.row(i).data(), 1, &j, &dd) == 1 && dd < d2) {
      (*idx)[i] = j;
      (*dist2)[i] = dd;
    }
  }
}

}  // namespace

const char* icp_status_name(IcpStatus s) {
  switch (s) {
    case IcpStatus::kConverged: return "converged";
    case IcpStatus::kMaxIterations: return "max_iterations";
    case IcpStatus::kNoCorrespondences: return "no_correspondences";
  }
  return "?";
}

void IcpOptions::validate() const {
  COTREG_CHECK(std::isfinite(max_correspondence_distance) && max_correspondence_distance > 0, "IcpOptions: max_correspondence_distance must be > 0");
  COTREG_CHECK(max_iterations >= 1, "IcpOptions: max_iterations must be >= 1");
  COTREG_CHECK(loss == RobustLoss::kNone || (std::isfinite(loss_scale) && loss_scale > 0), "IcpOptions: loss_scale must be > 0");
  COTREG_CHECK(rotation_tolerance_deg >= 0 && translation_tolerance >= 0, "IcpOptions: tolerances must be >= 0");
  COTREG_CHECK(solver_iterations >= 1, "IcpOptions: solver_iterations must be >= 1");
}

IcpResult icp_refine(const PointCloud& source, const PointCloud& target, const Eigen::Matrix4d& T_init, const IcpOptions& opts) {
  opts.validate();
  COTREG_CHECK(target.has_normals(), "icp_refine: the target cloud needs normals (point-to-plane)");
  COTREG_CHECK(T_init.allFinite(), "icp_refine: T_init has NaN/Inf");
  point_cloud_validate(source, "icp_refine source");
  point_cloud_validate(target, "icp_refine target");
  IcpResult res;
  res.T = T_init;
  const KdTree tree(target.points);
  const float d2 = static_cast<float>(opts.max_correspondence_distance * opts.max_correspondence_distance);
  std::vector<int32_t> idx;
  std::vector<float> dist2;
  res.status = IcpStatus::kMaxIterations;
  for (int iter = 0; iter < opts.max_iterations; ++iter) {
    const PointsF moved = transform_points(res.T, source.points);
    nearest(moved, tree, d2, &idx, &dist2);
    ceres::Problem::Options popts;
    popts.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    popts.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(popts);
    std::unique_ptr<ceres::LossFunction> loss;
    if (opts.loss == RobustLoss::kHuber) loss = std::make_unique<ceres::HuberLoss>(opts.loss_scale);
    else if (opts.loss == RobustLoss::kCauchy) loss = std::make_unique<ceres::CauchyLoss>(opts.loss_scale);
    double aa[3] = {0, 0, 0}, tr[3] = {0, 0, 0};
    int used = 0;
    for (Eigen::Index i = 0; i < moved.rows(); ++i) {
      if (idx[i] < 0) continue;
      problem.AddResidualBlock(PointToPlaneCost::Create(moved.row(i).cast<double>().transpose(),
                                                        target.points.row(idx[i]).cast<double>().transpose(),
                                                        target.normals.row(idx[i]).cast<double>().transpose()),
                               loss.get(), aa, tr);
      ++used;
    }
    if (used < 6) {
      res.status = IcpStatus::kNoCorrespondences;
      break;
    }
    ceres::Solver::Options sopts;
    sopts.linear_solver_type = ceres::DENSE_QR;
    sopts.max_num_iterations = opts.solver_iterations;
    sopts.num_threads = 1;
    sopts.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(sopts, &problem, &summary);
    const Eigen::Vector3d aav(aa[0], aa[1], aa[2]);
    const double angle = aav.norm();
    const Eigen::Matrix3d dR = angle > 0 ? Eigen::AngleAxisd(angle, aav / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    const Eigen::Matrix4d dT = transform_from_rt(dR, Eigen::Vector3d(tr[0], tr[1], tr[2]));
    res.T = dT * res.T;
    res.iterations = iter + 1;
    if (angle * 180.0 / M_PI < opts.rotation_tolerance_deg && Eigen::Vector3d(tr[0], tr[1], tr[2]).norm() < opts.translation_tolerance) {
      res.status = IcpStatus::kConverged;
      break;
    }
  }
  // Final fitness / RMSE under T (Open3D's definitions).
  const PointsF moved = transform_points(res.T, source.points);
  nearest(moved, tree, d2, &idx, &dist2);
  double sse = 0;
  int cnt = 0;
  for (std::size_t i = 0; i < idx.size(); ++i)
    if (idx[i] >= 0) {
      ++cnt;
      sse += dist2[i];
    }
  res.correspondences = cnt;
  res.fitness = source.size() ? static_cast<double>(cnt) / static_cast<double>(source.size()) : 0.0;
  res.inlier_rmse = cnt ? std::sqrt(sse / cnt) : 0.0;
  if (cnt == 0) res.status = IcpStatus::kNoCorrespondences;
  return res;
}

}  // namespace cotreg
