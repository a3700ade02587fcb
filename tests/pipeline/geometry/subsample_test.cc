#include "pipeline/geometry/subsample.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/check.h"
#include "pipeline/io/ply.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

// Five points in three voxels of 0.1 (A, B, A, C, B): voxel 2's first point is input row 3.
PointCloud hand_case() {
  PointCloud c;
  c.points.resize(5, 3);
  c.points << 0.01, 0.01, 0.01,   // voxel A
              0.5, 0.5, 0.5,      // voxel B
              0.03, 0.05, 0.07,   // voxel A
              -0.01, 0, 0,        // voxel C (floor(-0.1) = -1)
              0.52, 0.58, 0.5;    // voxel B
  return c;
}

TEST(VoxelSubsample, BarycentreAndAssignmentOnHandCase) {
  const PointCloud c = hand_case();
  const VoxelResult r = voxel_subsample(c, {0.1, VoxelMode::kBarycentre});
  ASSERT_EQ(r.cloud.size(), 3);
  EXPECT_EQ(r.point_to_voxel, (std::vector<int32_t>{0, 1, 0, 2, 1}));
  EXPECT_EQ(r.voxel_count, (std::vector<int32_t>{2, 2, 1}));
  EXPECT_EQ(r.first_index, (std::vector<int32_t>{0, 1, 3}));
  EXPECT_NEAR(r.cloud.points(0, 0), 0.02, 1e-7);
  EXPECT_NEAR(r.cloud.points(0, 2), 0.04, 1e-7);
  EXPECT_NEAR(r.cloud.points(1, 1), 0.54, 1e-7);
  EXPECT_NEAR(r.cloud.points(2, 0), -0.01, 1e-7);
  const VoxelResult f = voxel_subsample(c, {0.1, VoxelMode::kFirstPoint});
  EXPECT_EQ(f.cloud.points.row(1), c.points.row(1));
  EXPECT_EQ(f.cloud.points.row(2), c.points.row(3));
}

TEST(VoxelSubsample, Open3dAnchorIsMinBoundMinusHalfVoxel) {
  // Points on the origin-anchored 0.1 grid, one per voxel there; Open3D's grid starts at
  // min - 0.05, so x = 0.02 and 0.08 (and 0.12, 0.18) share voxels.
  PointCloud c;
  c.points.resize(4, 3);
  c.points << 0.02, 0, 0,  0.08, 0, 0,  0.12, 0, 0,  0.18, 0, 0;
  EXPECT_EQ(voxel_subsample(c, {0.1, VoxelMode::kBarycentre, VoxelAnchor::kOrigin}).cloud.size(), 2);
  const VoxelResult r = voxel_subsample(c, {0.1, VoxelMode::kBarycentre, VoxelAnchor::kOpen3d});
  // keys floor((x - (0.02 - 0.05)) / 0.1) = floor(0.5), floor(1.1), floor(1.5), floor(2.1) → 0, 1, 1, 2
  ASSERT_EQ(r.cloud.size(), 3);
  EXPECT_EQ(r.point_to_voxel, (std::vector<int32_t>{0, 1, 1, 2}));
  EXPECT_NEAR(r.cloud.points(1, 0), 0.10, 1e-7);
}

TEST(VoxelSubsample, KeepFirstReproducesThe3DMatchDs025File) {
  // README rule: the .ds025 file is the keep-first 2.5 cm subsample of the full cloud.
  const std::string dir = test::data_dir() + "/3dmatch/fragments/7-scenes-redkitchen/";
  const PointCloud full = ply_read(dir + "cloud_bin_0.ply");
  const PointCloud ds = ply_read(dir + "cloud_bin_0.ds025.ply");
  const VoxelResult r = voxel_subsample(full, {0.025, VoxelMode::kFirstPoint});
  ASSERT_EQ(r.cloud.size(), ds.size());
  EXPECT_EQ((r.cloud.points - ds.points).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(VoxelSubsample, NormalsAveragedAndRenormalised) {
  PointCloud c;
  c.points.resize(2, 3);
  c.points << 0, 0, 0, 0.01, 0, 0;
  c.normals.resize(2, 3);
  c.normals << 1, 0, 0, 0, 1, 0;
  const VoxelResult r = voxel_subsample(c, {1.0, VoxelMode::kBarycentre});
  ASSERT_TRUE(r.cloud.has_normals());
  EXPECT_NEAR(r.cloud.normals(0, 0), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(r.cloud.normals.row(0).norm(), 1.0, 1e-6);
}

// Opposed normals in one voxel sum to zero: the voxel takes its first point's normal, not NaN.
TEST(VoxelSubsample, OpposedNormalsFallBackToTheFirstPointsNormal) {
  PointCloud c;
  c.points.resize(2, 3);
  c.points << 0, 0, 0, 0.01, 0, 0;
  c.normals.resize(2, 3);
  c.normals << 0, 0, 1, 0, 0, -1;
  const VoxelResult r = voxel_subsample(c, {1.0, VoxelMode::kBarycentre});
  ASSERT_EQ(r.cloud.size(), 1);
  EXPECT_TRUE(r.cloud.normals.allFinite());
  EXPECT_EQ(r.cloud.normals.row(0), Eigen::RowVector3f(0, 0, 1));
}

TEST(VoxelSubsample, RejectsBadInput) {
  PointCloud c;
  c.points = test::random_points(4, 1);
  EXPECT_THROW(voxel_subsample(c, {0.0, VoxelMode::kBarycentre}), Error);
  c.points(2, 1) = NAN;
  EXPECT_THROW(voxel_subsample(c, {0.1, VoxelMode::kBarycentre}), Error);
  PointCloud empty;
  EXPECT_EQ(voxel_subsample(empty, {0.1, VoxelMode::kBarycentre}).cloud.size(), 0);
}

TEST(VoxelSubsample, ExtentBeyondTheGridNamesTheAxisAndItsSpan) {
  PointCloud c;
  c.points = test::random_points(5, 2);
  c.points(3, 2) = 1e30f;  // finite, but 1e32 voxels of 1 cm from the origin
  const std::string msg = test::error_message([&] {
    voxel_subsample(c, {0.01, VoxelMode::kBarycentre});
  });
  EXPECT_NE(msg.find("z coordinates span"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1e+30]"), std::string::npos) << msg;
  c.points(3, 2) = 3e16f;  // 3e18 voxels of 1 cm: still within the grid
  EXPECT_EQ(voxel_subsample(c, {0.01, VoxelMode::kBarycentre}).cloud.size(), 5);
}

// The voxel's normal is its first point's: voxel 2's first point is input row 3, not row 2.
TEST(VoxelSubsample, KeepFirstTakesTheFirstPointsNormal) {
  PointCloud c = hand_case();
  c.normals = c.points.rowwise().normalized();  // a different normal per point
  const VoxelResult f = voxel_subsample(c, {0.1, VoxelMode::kFirstPoint});
  ASSERT_EQ(f.first_index, (std::vector<int32_t>{0, 1, 3}));
  ASSERT_TRUE(f.cloud.has_normals());
  for (int v = 0; v < 3; ++v)
    EXPECT_EQ(f.cloud.normals.row(v), c.normals.row(f.first_index[v])) << v;
}

// The fallback for cancelled normals is the voxel's first input point, also when that is not the
// voxel's output row (voxel 1 starts at input row 2).
TEST(VoxelSubsample, OpposedNormalsInALaterVoxelFallBackToItsOwnFirstPoint) {
  PointCloud c;
  c.points.resize(4, 3);
  c.points << 0, 0, 0,  // voxel 0
      0.01, 0, 0,       //
      2.0, 0, 0,        // voxel 1
      2.01, 0, 0;       //
  c.normals.resize(4, 3);
  c.normals << 1, 0, 0,  //
      1, 0, 0,           //
      0, 0, 1,           //
      0, 0, -1;
  const VoxelResult r = voxel_subsample(c, {1.0, VoxelMode::kBarycentre});
  ASSERT_EQ(r.first_index, (std::vector<int32_t>{0, 2}));
  EXPECT_EQ(r.cloud.normals.row(0), Eigen::RowVector3f(1, 0, 0));
  EXPECT_EQ(r.cloud.normals.row(1), Eigen::RowVector3f(0, 0, 1));
}

TEST(VoxelSubsample, RejectsAnInfiniteOrNaNVoxelSize) {
  PointCloud c;
  c.points = test::random_points(4, 1);
  EXPECT_THROW(voxel_subsample(c, {INFINITY, VoxelMode::kBarycentre}), Error);
  EXPECT_THROW(voxel_subsample(c, {NAN, VoxelMode::kBarycentre}), Error);
}

}  // namespace
}  // namespace cotreg
