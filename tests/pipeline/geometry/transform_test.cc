#include "pipeline/geometry/transform.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

Transform make_T(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return transform_from_rt(Eigen::AngleAxisd(angle_deg * M_PI / 180, axis.normalized()).toRotationMatrix(), t);
}

TEST(Transform, InverseComposesToIdentity) {
  const Transform T = make_T(37, {1, 2, 3}, {0.5, -1, 2});
  EXPECT_LT((transform_compose(T, transform_inverse(T)) - Transform::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((transform_compose(transform_inverse(T), T) - Transform::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(transform_is_rigid(T));
  Transform bad = T;
  bad(0, 0) *= 1.1;
  EXPECT_FALSE(transform_is_rigid(bad));
}

TEST(Transform, RigidDeviationMeasuresOrthonormalityDeterminantAndLastRow) {
  const Transform T = make_T(37, {1, 2, 3}, {0.5, -1, 2});
  EXPECT_LT(transform_rigid_deviation(T), 1e-14);
  Transform scaled = T;
  scaled.topLeftCorner<3, 3>() *= 2;  // R^T R = 4 I, det 8
  EXPECT_NEAR(transform_rigid_deviation(scaled), 7.0, 1e-12);
  Transform mirror = T;
  mirror.col(0).head<3>() *= -1;  // orthonormal, det -1
  EXPECT_NEAR(transform_rigid_deviation(mirror), 2.0, 1e-12);
  Transform row = T;
  row(3, 1) = 0.25;
  EXPECT_NEAR(transform_rigid_deviation(row), 0.25, 1e-15);
  Transform nan = T;
  nan(1, 3) = std::nan("");
  EXPECT_TRUE(std::isinf(transform_rigid_deviation(nan)));
  EXPECT_FALSE(transform_is_rigid(nan));
}

TEST(Transform, ComposeAppliesRightFirst) {
  const Transform a = make_T(90, {0, 0, 1}, {0, 0, 0}), b = make_T(0, {0, 0, 1}, {1, 0, 0});
  const Eigen::Vector4d p = transform_compose(a, b) * Eigen::Vector4d(0, 0, 0, 1);
  EXPECT_NEAR(p.x(), 0, 1e-12);  // translate to (1,0,0), then rotate 90° about z → (0,1,0)
  EXPECT_NEAR(p.y(), 1, 1e-12);
}

TEST(Transform, RotationErrorMatchesKnownAngles) {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_NEAR(rotation_error_deg(I, make_T(30, {0, 1, 0}, Eigen::Vector3d::Zero()).topLeftCorner<3, 3>()), 30.0, 1e-9);
  EXPECT_NEAR(rotation_error_deg(I, make_T(180, {1, 1, 0}, Eigen::Vector3d::Zero()).topLeftCorner<3, 3>()), 180.0, 1e-6);
  EXPECT_NEAR(rotation_error_deg(I, I), 0.0, 1e-6);
  EXPECT_NEAR(translation_error({1, 2, 3}, {1, 2, 5}), 2.0, 1e-15);
}

TEST(Transform, TransformPointsAndNormals) {
  const Transform T = make_T(90, {0, 0, 1}, {1, 2, 3});
  PointsF p(1, 3);
  p << 1, 0, 0;
  const PointsF q = transform_points(T, p);
  EXPECT_NEAR(q(0, 0), 1, 1e-6);
  EXPECT_NEAR(q(0, 1), 3, 1e-6);
  EXPECT_NEAR(q(0, 2), 3, 1e-6);
  const PointsF n = transform_normals(T, p);
  EXPECT_NEAR(n(0, 1), 1, 1e-6);
  EXPECT_NEAR(n(0, 0), 0, 1e-6);
}

// A pose between clouds held about origins: the local pose maps the local points, the file-frame
// pose the file points, and the two conversions undo each other (exactly in R, to 1e-9 in t at
// UTM-like origins).
TEST(Transform, LocalAndFileFramePosesMapTheirPointsAndInvertEachOther) {
  const Transform T = make_T(23, {0.3, -1, 2}, {1.5, -4, 0.25});
  const Eigen::Vector3d o_s(512345.678, 5401234.567, 321.0), o_t(512360.5, 5401201.25, 318.75);
  const Transform L = transform_to_local(T, o_s, o_t);
  EXPECT_TRUE((L.topLeftCorner<3, 3>() == T.topLeftCorner<3, 3>()));
  EXPECT_TRUE(L.row(3) == T.row(3));
  for (const Eigen::Vector3d& q :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(12.5, -30, 4)}) {  // local source points
    const Eigen::Vector3d world = T.topLeftCorner<3, 3>() * (o_s + q) + T.topRightCorner<3, 1>();
    const Eigen::Vector3d local = L.topLeftCorner<3, 3>() * q + L.topRightCorner<3, 1>();
    EXPECT_LT((world - (o_t + local)).cwiseAbs().maxCoeff(), 1e-8);
  }
  const Transform back = transform_from_local(L, o_s, o_t);
  EXPECT_LT((back - T).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_TRUE(transform_from_local(T, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()) ==
              T);  // zero origins: T itself
}

}  // namespace
}  // namespace cotreg
