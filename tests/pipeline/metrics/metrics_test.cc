#include "pipeline/metrics/metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

Eigen::Matrix4d rot_x(double rad, const Eigen::Vector3d& t = Eigen::Vector3d::Zero()) {
  return transform_from_rt(Eigen::AngleAxisd(rad, Eigen::Vector3d::UnitX()).toRotationMatrix(), t);
}

TEST(Metrics, RreRteRmseHandComputed) {
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  EXPECT_NEAR(metrics_rre_deg(rot_x(M_PI / 2), I), 90.0, 1e-9);
  EXPECT_NEAR(metrics_rte(rot_x(0, {0.3, 0.4, 0}), I), 0.5, 1e-12);
  PointsF p(2, 3);
  p << 1, 0, 0, -1, 2, 0;
  EXPECT_NEAR(metrics_rmse(p, rot_x(0, {0.3, 0.4, 0}), I), 0.5, 1e-7);
  // 180° about x: (1,0,0) stays, (-1,2,0) → (-1,-2,0): distances 0 and 4 → sqrt(16/2)
  EXPECT_NEAR(metrics_rmse(p, rot_x(M_PI), I), std::sqrt(8.0), 1e-6);
}

TEST(Metrics, ThreeDMatchErrorHandComputed) {
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  info.diagonal() << 5000, 5000, 5000, 300, 200, 100;
  info(0, 3) = info(3, 0) = 1000;  // translation-x / rotation-x coupling
  const Eigen::Matrix4d T_gt = rot_x(0.3, {1, 2, 3});
  // Pure translation error (0.1, 0, 0) in the ground-truth frame: e² = 5000 * 0.01 / 5000.
  const Eigen::Matrix4d T_est = T_gt * rot_x(0, {0.1, 0, 0});
  EXPECT_NEAR(metrics_3dmatch_error2(T_est, T_gt, info), 0.01, 1e-12);
  // Rotation θ = 0.2 about x plus translation 0.1: ξ = [0.1, 0, 0, sin(0.1), 0, 0].
  const Eigen::Matrix4d T_est2 = T_gt * rot_x(0.2, {0.1, 0, 0});
  const double qx = std::sin(0.1);
  const double expect = (5000 * 0.01 + 2 * 1000 * 0.1 * qx + 300 * qx * qx) / 5000;
  EXPECT_NEAR(metrics_3dmatch_error2(T_est2, T_gt, info), expect, 1e-12);
  // A rotation of -0.2 rad (q_x < 0) gives the cross term with the opposite sign.
  const double expect_neg = (5000 * 0.01 - 2 * 1000 * 0.1 * qx + 300 * qx * qx) / 5000;
  EXPECT_NEAR(metrics_3dmatch_error2(T_gt * rot_x(-0.2, {0.1, 0, 0}), T_gt, info), expect_neg, 1e-12);
  // q and -q are the same rotation; the official script (transforms3d's mat2quat) takes w >= 0.
  // Beyond 120 deg (trace < 0) Eigen's matrix-to-quaternion can return w < 0: at -2.5 rad about
  // x it gives x > 0, w < 0, and without the sign fix the cross term flips.
  const double qx_big = std::sin(-1.25);  // w = cos(-1.25) > 0
  const double expect_big = (5000 * 0.01 + 2 * 1000 * 0.1 * qx_big + 300 * qx_big * qx_big) / 5000;
  EXPECT_NEAR(metrics_3dmatch_error2(T_gt * rot_x(-2.5, {0.1, 0, 0}), T_gt, info), expect_big, 1e-12);
  info(0, 0) = 0;
  EXPECT_THROW(metrics_3dmatch_error2(T_est, T_gt, info), Error);
}

// The matrix of points moved by o, taken about o, is the matrix of the points; and with it and
// the poses about o, e^2 is the small-motion mean squared point error (here 5.60e-4 m^2), which the
// frame 2.3e4 m away cannot give: its second-order term (|p| theta^2 / 2 = 0.14 m) makes e^2 0.020.
TEST(Metrics, ThreeDMatchInfoAboutAnOriginIsTheMatrixOfThePointsThere) {
  Eigen::MatrixX3d p(5, 3);
  p << 1, 0, 0, 0, 2, 0, 0, 0, 3, -1, 1, 0.5, 0.2, -0.7, 1;
  const Eigen::Vector3d o(1e4, -2e4, 3e3);
  const Eigen::MatrixX3d moved = p.rowwise() + o.transpose();
  const Eigen::Matrix<double, 6, 6> info = test::threedmatch_info(p);
  const Eigen::Matrix<double, 6, 6> about =
      metrics_3dmatch_info_about(test::threedmatch_info(moved), o);
  EXPECT_LT((about - info).cwiseAbs().maxCoeff(), 1e-6 * info.cwiseAbs().maxCoeff());
  EXPECT_TRUE(metrics_3dmatch_info_about(info, Eigen::Vector3d::Zero()) == info);
  // A 0.2 deg, 2 cm error about the points' frame.
  const Eigen::Matrix4d T_gt = rot_x(0.3, {1, 2, 3});
  const Eigen::Matrix4d T_est =
      T_gt *
      transform_from_rt(
          Eigen::AngleAxisd(0.0035, Eigen::Vector3d(1, 2, 2).normalized()).toRotationMatrix(),
          {0.02, 0, -0.01});
  double sse = 0;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const Eigen::Vector3d q = p.row(i).transpose();
    sse += (transform_inverse(T_gt) * T_est * q.homogeneous() - q.homogeneous()).squaredNorm();
  }
  const double mse = sse / static_cast<double>(p.rows());
  EXPECT_NEAR(metrics_3dmatch_error2(T_est, T_gt, info), mse, 0.01 * mse);
  const Eigen::Matrix4d T_est_w = transform_from_local(T_est, o, o),
                        T_gt_w = transform_from_local(T_gt, o, o);
  EXPECT_NEAR(metrics_3dmatch_error2(transform_to_local(T_est_w, o, o),
                                     transform_to_local(T_gt_w, o, o), about),
              mse, 0.01 * mse);
  EXPECT_GT(metrics_3dmatch_error2(T_est_w, T_gt_w, test::threedmatch_info(moved)), 2 * mse);
}

TEST(Metrics, InlierRatioAndKittiSuccess) {
  PointsF s(4, 3), t(4, 3);
  s << 0, 0, 0,  1, 0, 0,  2, 0, 0,  3, 0, 0;
  t << 0.05f, 0, 0,  1.2f, 0, 0,  2, 0.0999f, 0,  3, 0, 0.1001f;
  EXPECT_NEAR(metrics_inlier_ratio(s, t, Eigen::Matrix4d::Identity(), 0.1), 0.5, 1e-12);
  EXPECT_TRUE(metrics_kitti_success(4.9, 1.9));
  EXPECT_FALSE(metrics_kitti_success(5.0, 0.1));
  EXPECT_FALSE(metrics_kitti_success(1.0, 2.0));
}

TEST(Metrics, RecallCountsFirstRecordAndSkipsConsecutive) {
  // Scene A: (0, 7) is the first gt.log record and non-consecutive: it MUST count (the PRED/COFI
  // off-by-one drops it). (3, 4) is consecutive and does not count. Scene B: one failure.
  std::vector<ThreeDMatchPairOutcome> p = {
      {"A", 0, 7, true, 0.01, 0.2},  {"A", 3, 4, true, 0.5, 0.01}, {"A", 1, 5, true, 0.05, 0.06},
      {"B", 0, 2, true, 0.039, 0.3}, {"B", 2, 9, true, 0.041, 0.05}, {"B", 4, 8, false, 0.0, 0.9}};
  const RecallSummary rr = metrics_3dmatch_recall(p);
  ASSERT_EQ(rr.scenes.size(), 2u);
  EXPECT_EQ(rr.scenes[0].counted, 2);    // (0,7), (1,5)
  EXPECT_EQ(rr.scenes[0].succeeded, 1);  // 0.01 < 0.04; 0.05 fails
  EXPECT_EQ(rr.scenes[1].counted, 2);    // (4,8) has no info record
  EXPECT_EQ(rr.scenes[1].succeeded, 1);
  EXPECT_NEAR(rr.mean_over_scenes, 0.5, 1e-12);
  const RecallSummary fmr = metrics_feature_matching_recall(p);
  EXPECT_EQ(fmr.scenes[0].counted, 3);  // consecutive pairs count for FMR
  EXPECT_NEAR(fmr.scenes[0].recall, 2.0 / 3.0, 1e-12);  // 0.2, 0.06 > 0.05; 0.01 not
  EXPECT_NEAR(fmr.scenes[1].recall, 2.0 / 3.0, 1e-12);  // 0.05 is not > 0.05
  EXPECT_NEAR(fmr.mean_over_scenes, 2.0 / 3.0, 1e-12);
}

// The official recall is the mean of the per-scene recalls, not the share of all pairs: with
// scenes of 1, 2 and 3 counted pairs the two differ.
TEST(Metrics, RecallIsTheMeanOverScenesNotOverPairs) {
  std::vector<ThreeDMatchPairOutcome> p = {
      {"A", 0, 5, true, 0.01, 0.2},                                  // 1 of 1
      {"B", 0, 5, true, 0.01, 0.2},  {"B", 1, 6, true, 0.5, 0.2},    // 1 of 2
      {"C", 0, 5, true, 0.5, 0.2},   {"C", 1, 6, true, 0.5, 0.01}, {"C", 2, 7, true, 0.5, 0.01}};  // 0 of 3
  const RecallSummary rr = metrics_3dmatch_recall(p);
  EXPECT_EQ(rr.counted, 6);
  EXPECT_EQ(rr.succeeded, 2);
  EXPECT_NEAR(rr.mean_over_scenes, (1.0 + 0.5 + 0.0) / 3.0, 1e-12);  // pooled would be 2 / 6
  const RecallSummary fmr = metrics_feature_matching_recall(p);
  EXPECT_NEAR(fmr.mean_over_scenes, (1.0 + 1.0 + 1.0 / 3.0) / 3.0, 1e-12);  // pooled 4 / 6
}

// metrics_evaluate_pair's inlier ratio uses the 3DMatch tau_1 = 10 cm: a correspondence 7 cm
// off under the ground truth is an inlier, one 12 cm off is not.
TEST(Metrics, EvaluatePairCountsInliersWithinTenCentimetres) {
  PointsF s(3, 3), t(3, 3);
  s << 0, 0, 0,  1, 0, 0,  2, 0, 0;
  t << 0, 0.07f, 0,  1, 0, 0.12f,  2, 0, 0;
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  const PairMetrics m = metrics_evaluate_pair(s, I, I, s, t, nullptr);
  EXPECT_NEAR(m.inlier_ratio, 2.0 / 3.0, 1e-12);
  EXPECT_FALSE(m.has_info);
  EXPECT_TRUE(m.success_rmse);
}

}  // namespace
}  // namespace cotreg
