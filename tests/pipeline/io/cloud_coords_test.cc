#include "pipeline/io/cloud_coords.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/check.h"
#include "tests/error_message.h"

namespace cotreg {
namespace {

// A 1 x 1 x 1 box (8 corners and a few inner points) times `scale`, moved by `offset`.
PointsD box(const Eigen::Vector3d& offset, double scale) {
  PointsD p(11, 3);
  for (int k = 0; k < 8; ++k) p.row(k) << (k & 1), (k >> 1 & 1), (k >> 2 & 1);
  p.row(8) << 0.25, 0.5, 0.75;
  p.row(9) << 0.123456789, 0.987654321, 0.314159265;
  p.row(10) << 0.5, 0.5, 0.5;
  return (scale * p).rowwise() + offset.transpose();
}

// UTM-like coordinates (x ~ 5e5, y ~ 5e6): float32 resolves 0.5 m in y there.
const Eigen::Vector3d kUtm(512345.678, 5401234.567, 321.0);

TEST(CloudCoords, FarMeansBeyond128TimesTheExtentInAnyUnits) {
  for (const double scale : {1e-3, 1.0, 1e3}) {  // mm, m, km: the same answer
    EXPECT_FALSE(cloud_coords_far(box({100 * scale, 0, 0}, scale)))
        << scale;  // |c| <= 101 x extent
    EXPECT_TRUE(cloud_coords_far(box({200 * scale, 0, 0}, scale))) << scale;
    EXPECT_TRUE(cloud_coords_far(box({0, 0, -200 * scale}, scale)))
        << scale;  // any axis, either sign
  }
  EXPECT_FALSE(cloud_coords_far(PointsD(0, 3)));
  EXPECT_FALSE(cloud_coords_far(box(kUtm, 0)));  // zero extent: nothing to resolve
  EXPECT_TRUE(cloud_coords_far(box(kUtm, 70)));
}

TEST(CloudCoords, TheFileFrameRefusesADoubleCloudThatFloatWouldCoarsen) {
  CloudCoords far{box(kUtm, 70), PointsF(0, 3)};
  const std::string msg =
      test::error_message([&] { cloud_coords_file_frame(std::move(far), "utm.ply"); });
  EXPECT_EQ(
      msg.rfind("utm.ply: the coordinates reach 5.4013e+06, 77161 times the cloud's extent (70), ",
                0),
      0u)
      << msg;
  EXPECT_NE(msg.find("where float32 rounds them by up to 0."), std::string::npos)
      << msg;  // 0.25 m at 5.4e6
  EXPECT_NE(msg.find("`cotreg register`"), std::string::npos) << msg;

  // The same cloud as a float32 file holds it: nothing more is lost here, so it reads as before.
  const PointsD exact = box(kUtm, 70).cast<float>().cast<double>();
  CloudCoords stored{exact, PointsF(0, 3)};
  const PointCloud c = cloud_coords_file_frame(std::move(stored), "utm_f32.ply");
  EXPECT_TRUE(c.points.cast<double>() == exact);

  // Near its origin a double cloud reads rounded to float32, as before.
  const PointsD near = box({3, 1, 2}, 2.5);
  CloudCoords n{near, PointsF(0, 3)};
  EXPECT_TRUE(cloud_coords_file_frame(std::move(n), "near.ply").points == near.cast<float>());
}

TEST(CloudCoords, LocalReCentresAFarCloudOnItsBoundingBox) {
  const PointsD p = box(kUtm, 70);
  PointsF normals = PointsF::Constant(p.rows(), 3, 0.f);
  normals.col(2).setOnes();
  const LocalCloud c = cloud_coords_local(CloudCoords{p, normals});
  const Eigen::Vector3d centre = kUtm + Eigen::Vector3d::Constant(35);
  EXPECT_LT((c.origin - centre).cwiseAbs().maxCoeff(), 1e-9);
  // Each point back in the file's frame to float32 precision at the cloud's own scale (35 m from
  // its centre: 2^-24 * 35 = 2e-6 m), not at 5.4e6 m (0.25 m).
  const PointsD back = c.cloud.points.cast<double>().rowwise() + c.origin.transpose();
  EXPECT_LT((back - p).cwiseAbs().maxCoeff(), 4e-6);
  EXPECT_GT((p.cast<float>().cast<double>() - p).cwiseAbs().maxCoeff(),
            0.1);  // what float32 alone keeps
  ASSERT_EQ(c.cloud.normals.rows(), normals.rows());
  EXPECT_TRUE(c.cloud.normals == normals);

  // Near its origin: a zero origin and bit for bit the file-frame cloud.
  const PointsD near = box({3, 1, 2}, 2.5);
  const LocalCloud n = cloud_coords_local(CloudCoords{near, PointsF(0, 3)});
  EXPECT_TRUE(n.origin.isZero(0));
  EXPECT_TRUE(n.cloud.points ==
              cloud_coords_file_frame(CloudCoords{near, PointsF(0, 3)}, "near.ply").points);
}

}  // namespace
}  // namespace cotreg
