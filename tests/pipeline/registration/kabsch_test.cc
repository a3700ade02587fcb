#include "pipeline/registration/kabsch.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "pipeline/geometry/transform.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

Eigen::Matrix4d test_T() {
  return transform_from_rt(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.2, -1, 0.5).normalized()).toRotationMatrix(), {0.3, -0.7, 1.2});
}

TEST(Kabsch, RecoversExactTransform) {
  const PointsF s = test::random_points(50, 1);
  const Eigen::Matrix4d T = test_T();
  const PointsF t = transform_points(T, s);
  const KabschResult r = kabsch_solve(s, t);
  ASSERT_EQ(r.status, KabschStatus::kOk);
  EXPECT_LT((r.T - T).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT(r.rmse, 1e-5);
}

TEST(Kabsch, ZeroWeightsIgnoreOutliers) {
  PointsF s = test::random_points(20, 2);
  const Eigen::Matrix4d T = test_T();
  PointsF t = transform_points(T, s);
  t.row(3) << 10, 10, 10;
  t.row(7) << -5, 0, 3;
  Eigen::VectorXd w = Eigen::VectorXd::Ones(20);
  w(3) = 0;
  w(7) = 0;
  const KabschResult r = kabsch_solve(s, t, w);
  ASSERT_EQ(r.status, KabschStatus::kOk);
  EXPECT_LT((r.T - T).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_GT((kabsch_solve(s, t).T - T).cwiseAbs().maxCoeff(), 1e-2);
}

TEST(Kabsch, ReflectedTargetStillGivesProperRotation) {
  const PointsF s = test::random_points(30, 3);
  PointsF t = s;
  t.col(0) *= -1;  // a mirror image: the unconstrained optimum is a reflection
  const KabschResult r = kabsch_solve(s, t);
  ASSERT_EQ(r.status, KabschStatus::kOk);
  EXPECT_NEAR((r.T.topLeftCorner<3, 3>().determinant()), 1.0, 1e-9);
  EXPECT_TRUE(transform_is_rigid(r.T, 1e-9));
}

TEST(Kabsch, StatusOnTooFewDegenerateAndBadInput) {
  const PointsF two = test::random_points(2, 4);
  EXPECT_EQ(kabsch_solve(two, two).status, KabschStatus::kTooFewPoints);
  PointsF line(5, 3);
  for (int i = 0; i < 5; ++i) line.row(i) << i * 0.1f, i * 0.2f, -i * 0.3f;
  const KabschResult d = kabsch_solve(line, line);
  EXPECT_EQ(d.status, KabschStatus::kDegenerate);
  EXPECT_TRUE(d.T.isIdentity());
  EXPECT_TRUE(d.T.allFinite());
  PointsF nan = test::random_points(5, 5);
  nan(2, 1) = NAN;
  EXPECT_EQ(kabsch_solve(nan, nan).status, KabschStatus::kBadInput);
  EXPECT_EQ(kabsch_solve(test::random_points(5, 6), test::random_points(4, 6)).status, KabschStatus::kBadInput);
  // The names the reports print (docs/decisions.md, "Kabsch").
  EXPECT_STREQ(kabsch_status_name(KabschStatus::kOk), "ok");
  EXPECT_STREQ(kabsch_status_name(KabschStatus::kTooFewPoints), "too_few_points");
  EXPECT_STREQ(kabsch_status_name(KabschStatus::kDegenerate), "degenerate");
  EXPECT_STREQ(kabsch_status_name(KabschStatus::kBadInput), "bad_input");
}

}  // namespace
}  // namespace cotreg
