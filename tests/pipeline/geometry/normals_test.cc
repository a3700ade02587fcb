#include "pipeline/geometry/normals.h"

#include <gtest/gtest.h>

#include <random>

#include "common/check.h"

namespace cotreg {
namespace {

TEST(Normals, PlaneNormalsOrientedTowardsViewpoint) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  PointsF p(500, 3);
  for (int i = 0; i < 500; ++i) p.row(i) << u(rng), u(rng), 2.0f;  // plane z = 2, sensor at the origin
  NormalOptions o;
  o.radius = 0.3;
  const NormalResult r = normals_estimate(p, o);
  EXPECT_EQ(r.num_degenerate, 0);
  for (int i = 0; i < 500; ++i) EXPECT_NEAR(r.normals(i, 2), -1.0f, 1e-5);
  o.orientation = NormalOrientation::kAlongAxis;
  const NormalResult a = normals_estimate(p, o);
  for (int i = 0; i < 500; ++i) EXPECT_NEAR(a.normals(i, 2), 1.0f, 1e-5);
}

TEST(Normals, SphereNormalsAreRadial) {
  std::mt19937 rng(2);
  std::normal_distribution<float> g;
  PointsF p(2000, 3);
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3f v(g(rng), g(rng), g(rng));
    p.row(i) = v.normalized().transpose();
  }
  NormalOptions o;
  o.radius = 0.15;
  o.viewpoint = Eigen::Vector3d(0, 0, 0);  // inside: normals point inwards
  const NormalResult r = normals_estimate(p, o);
  // The PCA normal of a curved patch is radial up to sampling noise: all inward, most within 8°.
  int close = 0;
  for (int i = 0; i < 2000; ++i) {
    const float c = -r.normals.row(i).dot(p.row(i));
    EXPECT_GT(c, 0.8f);
    close += c > 0.99f;
  }
  EXPECT_GT(close, 1900);
}

TEST(Normals, IsolatedPointsCountedAsDegenerate) {
  PointsF p(2, 3);
  p << 0, 0, 1, 10, 0, 1;
  const NormalResult r = normals_estimate(p, NormalOptions{});
  EXPECT_EQ(r.num_degenerate, 2);
  EXPECT_NEAR(r.normals.row(0).norm(), 1.0f, 1e-6);
  NormalOptions bad;
  bad.max_nn = 1;
  EXPECT_THROW(normals_estimate(p, bad), Error);
}

}  // namespace
}  // namespace cotreg
