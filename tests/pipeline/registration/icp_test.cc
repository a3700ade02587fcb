#include "pipeline/registration/icp.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/metrics/metrics.h"

namespace cotreg {
namespace {

// Three faces of a box (x = 0, y = 0, z = 0 planes): point-to-plane constrains all 6 DoF.
PointCloud box_corner(int n_per_face, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  PointCloud c;
  c.points.resize(3 * n_per_face, 3);
  c.normals.resize(3 * n_per_face, 3);
  for (int f = 0; f < 3; ++f)
    for (int i = 0; i < n_per_face; ++i) {
      Eigen::Vector3f p(u(rng), u(rng), u(rng)), n = Eigen::Vector3f::Zero();
      p(f) = 0;
      n(f) = 1;
      c.points.row(f * n_per_face + i) = p.transpose();
      c.normals.row(f * n_per_face + i) = n.transpose();
    }
  return c;
}

TEST(Icp, PointToPlaneConvergesFromSmallPerturbation) {
  const PointCloud tgt = box_corner(1500, 1);
  const Eigen::Matrix4d T_gt = transform_from_rt(Eigen::AngleAxisd(0.05, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(), {0.02, -0.01, 0.03});
  PointCloud src = box_corner(1500, 2);
  src.points = transform_points(transform_inverse(T_gt), src.points);
  for (RobustLoss loss : {RobustLoss::kHuber, RobustLoss::kCauchy, RobustLoss::kNone}) {
    IcpOptions o;
    o.max_correspondence_distance = 0.2;
    o.loss = loss;
    o.loss_scale = 0.01;
    o.max_iterations = 50;
    const IcpResult r = icp_refine(src, tgt, Eigen::Matrix4d::Identity(), o);
    EXPECT_EQ(r.status, IcpStatus::kConverged) << icp_status_name(r.status);
    EXPECT_LT(metrics_rre_deg(r.T, T_gt), 0.05);
    EXPECT_LT(metrics_rte(r.T, T_gt), 1e-3);
    EXPECT_GT(r.fitness, 0.9);
    EXPECT_LT(r.inlier_rmse, 0.03);  // point-to-point spacing of independent samples
    EXPECT_GT(r.iterations, 1);
  }
}

// The update is found on the moved source, so it composes on the left (T <- dT T). Far from the
// identity (90 deg, 2.7 m) a right-composed update would turn each translation step by R: the
// Gauss-Newton steps on a box corner converge in a few iterations only when composed correctly.
TEST(Icp, RefinesAnInitialPoseFarFromTheIdentity) {
  const PointCloud tgt = box_corner(1500, 1);
  const Eigen::Matrix4d T_gt = transform_from_rt(
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix(), {1.5, -2.0, 0.5});
  PointCloud src = box_corner(1500, 2);
  src.points = transform_points(transform_inverse(T_gt), src.points);
  const Eigen::Matrix4d dP = transform_from_rt(
      Eigen::AngleAxisd(3.0 * M_PI / 180, Eigen::Vector3d(0, 1, 2).normalized()).toRotationMatrix(), {0.02, 0.01, -0.02});
  IcpOptions o;
  o.max_correspondence_distance = 0.2;
  o.max_iterations = 15;
  const IcpResult r = icp_refine(src, tgt, dP * T_gt, o);
  EXPECT_EQ(r.status, IcpStatus::kConverged) << icp_status_name(r.status) << " after " << r.iterations;
  EXPECT_LT(metrics_rre_deg(r.T, T_gt), 0.05);
  EXPECT_LT(metrics_rte(r.T, T_gt), 1e-3);
}

// fitness and inlier_rmse as Open3D defines them, against a brute-force nearest neighbour: the
// share of source points with a target point within the distance, and the RMSE over those only
// (the 200 source points moved 1 m away are not in it).
TEST(Icp, FitnessAndRmseCountOnlyCorrespondencesWithinTheDistance) {
  const PointCloud tgt = box_corner(400, 8);
  PointCloud src = box_corner(400, 9);
  for (int i = 0; i < 200; ++i) src.points(i, 0) += 1.0f;
  IcpOptions o;
  o.max_correspondence_distance = 0.1;
  const IcpResult r = icp_refine(src, tgt, Eigen::Matrix4d::Identity(), o);
  const PointsF moved = transform_points(r.T, src.points);
  int cnt = 0;
  double sse = 0;
  for (Eigen::Index i = 0; i < moved.rows(); ++i) {
    const double d2 = (tgt.points.rowwise() - moved.row(i)).rowwise().squaredNorm().minCoeff();
    if (d2 < o.max_correspondence_distance * o.max_correspondence_distance) {
      ++cnt;
      sse += d2;
    }
  }
  ASSERT_GT(cnt, 0);
  ASSERT_LT(cnt, moved.rows() - 100);  // most moved points found nothing
  EXPECT_EQ(r.correspondences, cnt);
  EXPECT_NEAR(r.fitness, double(cnt) / double(moved.rows()), 1e-12);
  EXPECT_NEAR(r.inlier_rmse, std::sqrt(sse / cnt), 1e-6);
}

TEST(Icp, RobustLossResistsOutliers) {
  const PointCloud tgt = box_corner(1500, 3);
  PointCloud src = box_corner(1500, 4);
  const Eigen::Matrix4d T_gt = transform_from_rt(Eigen::Matrix3d::Identity(), {0.01, 0.01, -0.01});
  src.points = transform_points(transform_inverse(T_gt), src.points);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.05f, 0.15f);
  for (int i = 0; i < 600; ++i) src.points.row(i) += Eigen::RowVector3f(u(rng), u(rng), u(rng));  // 13 % gross outliers
  IcpOptions o;
  o.max_correspondence_distance = 0.2;
  o.loss = RobustLoss::kCauchy;
  o.loss_scale = 0.005;
  const double err_robust = metrics_rte(icp_refine(src, tgt, Eigen::Matrix4d::Identity(), o).T, T_gt);
  o.loss = RobustLoss::kNone;
  const double err_plain = metrics_rte(icp_refine(src, tgt, Eigen::Matrix4d::Identity(), o).T, T_gt);
  EXPECT_LT(err_robust, 0.5 * err_plain);
  EXPECT_LT(err_robust, 5e-3);
}

TEST(Icp, NeedsTargetNormalsAndReportsNoCorrespondences) {
  PointCloud tgt = box_corner(100, 6), src = box_corner(100, 7);
  IcpOptions o;
  o.max_correspondence_distance = 0.01;
  const Eigen::Matrix4d far = transform_from_rt(Eigen::Matrix3d::Identity(), {10, 0, 0});
  EXPECT_EQ(icp_refine(src, tgt, far, o).status, IcpStatus::kNoCorrespondences);
  EXPECT_STREQ(icp_status_name(IcpStatus::kNoCorrespondences), "no_correspondences");  // as the reports print it
  EXPECT_STREQ(icp_status_name(IcpStatus::kConverged), "converged");
  EXPECT_STREQ(icp_status_name(IcpStatus::kMaxIterations), "max_iterations");
  tgt.normals.resize(0, 3);
  EXPECT_THROW(icp_refine(src, tgt, Eigen::Matrix4d::Identity(), o), Error);
}

}  // namespace
}  // namespace cotreg
