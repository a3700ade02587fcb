#include "pipeline/train/crop_pairs.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/io/cloud_io.h"
#include "tests/error_message.h"

namespace cotreg {
namespace {

PointCloud random_cloud(int n, uint64_t seed) {
  Rng rng(seed);
  PointCloud c;
  c.points.resize(n, 3);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) c.points(i, k) = static_cast<float>(rng.uniform(-1.0, 1.0));
  return c;
}

TEST(CropPairs, SameSeedGivesBitIdenticalPair) {
  const PointCloud scan = random_cloud(5000, 1);
  CropPairOptions o;
  o.voxel = 0.05;
  const CropPair a = crop_pair_make(scan, o, 42);
  const CropPair b = crop_pair_make(scan, o, 42);
  const CropPair c = crop_pair_make(scan, o, 43);
  ASSERT_EQ(a.source.size(), b.source.size());
  EXPECT_TRUE(a.source.points == b.source.points);
  EXPECT_TRUE(a.target.points == b.target.points);
  EXPECT_TRUE(a.T_gt == b.T_gt);
  EXPECT_FALSE(a.T_gt == c.T_gt);
}

// measure_overlap off (the trainer's setting) skips only the measurement: the same pair, the
// same too-small verdicts (the redraw decision), overlap_measured left 0.
TEST(CropPairs, UnmeasuredOverlapLeavesThePairAndItsVerdictUnchanged) {
  const PointCloud scan = random_cloud(3000, 1);
  CropPairOptions on;
  on.voxel = 0.1;
  on.min_points =
      1700;  // within the crops' sizes (1530-1990 points): some seeds give a too-small pair
  CropPairOptions off = on;
  off.measure_overlap = false;
  int small = 0;
  for (uint64_t seed = 0; seed < 12; ++seed) {
    CropPair a, b;
    const bool ok_a = crop_pair_try_make(scan, on, seed, "s", &a);
    const bool ok_b = crop_pair_try_make(scan, off, seed, "s", &b);
    ASSERT_EQ(ok_a, ok_b) << seed;
    small += !ok_a;
    EXPECT_TRUE(a.source.points == b.source.points) << seed;
    EXPECT_TRUE(a.target.points == b.target.points) << seed;
    EXPECT_TRUE(a.T_gt == b.T_gt) << seed;
    EXPECT_EQ(a.overlap_drawn, b.overlap_drawn) << seed;
    EXPECT_EQ(b.overlap_measured, 0.0) << seed;
    if (ok_a) {
      EXPECT_GT(a.overlap_measured, 0.0) << seed;
    }
  }
  EXPECT_GT(small, 0);
  EXPECT_LT(small, 12);
}

// Without resampling and noise, the shared band is the same points in both crops, so T_gt must
// map exactly (overlap_drawn x source size) source points onto target points.
TEST(CropPairs, GroundTruthMapsSharedBandOntoTarget) {
  const PointCloud scan = random_cloud(4000, 2);
  CropPairOptions o;
  o.voxel = 0;
  o.noise_sigma = 0;
  o.overlap_radius = 1e-4;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    const CropPair p = crop_pair_make(scan, o, seed);
    EXPECT_EQ(p.source.size(), p.target.size());
    const PointsF moved = transform_points(p.T_gt, p.source.points);
    const KdTree tree(p.target.points);
    const KnnResult nn = knn_search(tree, moved, 1);
    int exact = 0;
    for (Eigen::Index i = 0; i < moved.rows(); ++i) exact += nn.dist2(i, 0) < 1e-8f;
    const double shared = static_cast<double>(exact) / static_cast<double>(moved.rows());
    EXPECT_NEAR(shared, p.overlap_drawn, 2.0 / moved.rows() + 1e-3) << "seed " << seed;
    EXPECT_NEAR(p.overlap_measured, shared, 1e-12);
    EXPECT_GE(p.overlap_drawn, o.overlap_min);
    EXPECT_LE(p.overlap_drawn, o.overlap_max);
    EXPECT_TRUE(transform_is_rigid(p.T_gt, 1e-9));
  }
}

// On a real indoor scan with resampling and noise the measured overlap (at r_o = 3.75 cm)
// follows the drawn one: both crops resample the same surface.
TEST(CropPairs, MeasuredOverlapFollowsDrawnOnRealScan) {
  const std::string path =
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/scannet_scene0000_00_recon.ply";
  const PointCloud scan = cloud_read(path);
  CropPairOptions o;
  for (uint64_t seed = 0; seed < 3; ++seed) {
    const CropPair p = crop_pair_make(scan, o, seed, path);
    EXPECT_GT(p.source.size(), 1000);
    EXPECT_GT(p.target.size(), 1000);
    EXPECT_NEAR(p.overlap_measured, p.overlap_drawn, 0.15) << "seed " << seed;
  }
}

TEST(CropPairs, HorizontalSplitKeepsTheVerticalExtentInBothCrops) {
  PointCloud scan = random_cloud(4000, 3);
  scan.points.col(2) *= 0.1f;  // a thin, LiDAR-like slab
  CropPairOptions o;
  o.split = CropSplit::kHorizontal;
  o.voxel = 0;
  o.noise_sigma = 0;
  o.max_rotation_deg = 0;
  o.max_translation = 0;
  const CropPair p = crop_pair_make(scan, o, 7);
  EXPECT_GT(p.source.points.col(2).maxCoeff() - p.source.points.col(2).minCoeff(), 0.18f);
  EXPECT_GT(p.target.points.col(2).maxCoeff() - p.target.points.col(2).minCoeff(), 0.18f);
}

TEST(CropPairs, RejectsBadScansAndOptions) {
  CropPairOptions o;
  EXPECT_THROW(crop_pair_make(PointCloud{}, o, 0, "empty.ply"), Error);
  PointCloud bad = random_cloud(100, 4);
  bad.points(5, 1) = std::nanf("");
  const std::string msg = test::error_message([&] { crop_pair_make(bad, o, 0, "nan.ply"); });
  EXPECT_NE(msg.find("nan.ply"), std::string::npos) << msg;
  PointCloud far = random_cloud(100, 4);
  far.points.row(7).setConstant(1e33f);  // finite, beyond any voxel grid: the resampling names the scan
  o.voxel = 0.025;
  const std::string msg2 = test::error_message([&] { crop_pair_make(far, o, 0, "far.ply"); });
  EXPECT_EQ(msg2.rfind("far.ply: voxel_subsample", 0), 0u) << msg2;
  o.voxel = 5.0;  // every crop collapses to a handful of voxels
  EXPECT_THROW(crop_pair_make(random_cloud(1000, 5), o, 0), Error);
  CropPairOptions b;
  b.overlap_min = 0.9;
  b.overlap_max = 0.5;
  EXPECT_THROW(b.validate(), Error);
  b = CropPairOptions{};
  b.max_rotation_deg = 200;
  EXPECT_THROW(b.validate(), Error);
}

TEST(RandomRigidTransform, IsRigidAndWithinTheLimits) {
  Rng rng(9);
  for (int k = 0; k < 100; ++k) {
    const Transform T = random_rigid_transform(rng, 30.0, 0.2);
    EXPECT_TRUE(transform_is_rigid(T, 1e-9));
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    EXPECT_LE(rotation_error_deg(R, Eigen::Matrix3d::Identity()), 30.0 + 1e-9);
    const Eigen::Vector3d t = T.topRightCorner<3, 1>();
    EXPECT_LE(t.cwiseAbs().maxCoeff(), 0.2 + 1e-12);
  }
}

}  // namespace
}  // namespace cotreg
