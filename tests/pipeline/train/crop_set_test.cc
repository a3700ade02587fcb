#include "pipeline/train/crop_set.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "common/check.h"
#include "common/rng.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/ply.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {
namespace fs = std::filesystem;

// A 2 x 2 x 1 m box surface sampled with 6000 points: a scan big enough for 5 cm crops.
std::string write_scan(const std::string& dir, const std::string& name) {
  Rng rng(7);
  PointCloud c;
  c.points.resize(6000, 3);
  for (int i = 0; i < 6000; ++i) {
    Eigen::Vector3d p(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 1));
    p[i % 3] = (i % 3 == 2) ? (i % 2 ? 0.0 : 1.0) : (i % 2 ? -1.0 : 1.0);
    c.points.row(i) = p.transpose().cast<float>();
  }
  fs::create_directories(dir);
  const std::string path = dir + "/" + name;
  ply_write(path, c);
  return path;
}

CropSetOptions small_options() {
  CropSetOptions o;
  o.per_scan = 3;
  o.seed = 5;
  o.crop.voxel = 0.05;
  o.crop.overlap_min = 0.3;
  o.crop.overlap_max = 0.5;
  o.crop.overlap_radius = 0.075;
  return o;
}

TEST(CropSet, WritesPairListWhoseGroundTruthAlignsTheCrops) {
  const std::string dir = test::temp_path("cropset_gt");
  const std::string scan = write_scan(dir, "box.ply");
  const CropSetResult r = crop_set_write({scan}, small_options(), dir + "/set");
  ASSERT_EQ(r.pairs.size(), 3u);
  const std::vector<PairEntry> back = pair_list_read(r.pair_list);
  ASSERT_EQ(back.size(), 3u);
  for (size_t k = 0; k < back.size(); ++k) {
    ASSERT_TRUE(back[k].has_gt);
    EXPECT_LT((back[k].T - r.pairs[k].entry.T).cwiseAbs().maxCoeff(), 1e-9);
    const PointCloud src = cloud_read(back[k].source);
    const PointCloud tgt = cloud_read(back[k].target);
    EXPECT_EQ(src.size(), r.pairs[k].source_points);
    // Under T, the measured share of source points lands within the overlap radius of the
    // target: recompute it from the files.
    PointsF moved = ((back[k].T.topLeftCorner<3, 3>() * src.points.cast<double>().transpose()).colwise() +
                     back[k].T.topRightCorner<3, 1>())
                        .transpose()
                        .cast<float>();
    const KdTree tree(tgt.points);
    int close = 0;
    for (Eigen::Index i = 0; i < moved.rows(); ++i) {
      const Eigen::RowVector3f q = moved.row(i);
      int32_t idx = 0;
      float d2 = 0;
      ASSERT_EQ(tree.knn_query(q.data(), 1, &idx, &d2), 1);
      if (d2 < 0.075f * 0.075f) ++close;
    }
    const double measured = static_cast<double>(close) / static_cast<double>(moved.rows());
    EXPECT_NEAR(measured, r.pairs[k].overlap_measured, 0.01);
    EXPECT_GT(measured, 0.2);
    // Each crop is moved independently: the ground truth is not the identity.
    EXPECT_GT((back[k].T - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-3);
  }
  EXPECT_TRUE(fs::exists(r.manifest));
  fs::remove_all(dir);
}

TEST(CropSet, SameSeedGivesByteIdenticalFilesAndAnotherSeedDiffers) {
  const std::string dir = test::temp_path("cropset_seed");
  const std::string scan = write_scan(dir, "box.ply");
  CropSetOptions o = small_options();
  const CropSetResult a = crop_set_write({scan}, o, dir + "/a");
  const CropSetResult b = crop_set_write({scan}, o, dir + "/b");
  o.seed = 6;
  const CropSetResult c = crop_set_write({scan}, o, dir + "/c");
  EXPECT_EQ(io_read_file(a.pair_list), io_read_file(b.pair_list));
  EXPECT_EQ(io_read_file(dir + "/a/clouds/box_2_src.ply"), io_read_file(dir + "/b/clouds/box_2_src.ply"));
  EXPECT_NE(io_read_file(a.pair_list), io_read_file(c.pair_list));
  // Each crop of a scan has its own draw, and so does each scan (by name): the same points
  // under another file name give other crops.
  for (size_t k = 1; k < a.pairs.size(); ++k) EXPECT_FALSE(a.pairs[k].entry.T == a.pairs[0].entry.T) << k;
  const std::string twin = write_scan(dir, "twin.ply");
  const CropSetResult d = crop_set_write({scan, twin}, small_options(), dir + "/d");
  ASSERT_EQ(d.pairs.size(), 6u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(d.pairs[k].entry.T == a.pairs[k].entry.T) << k;  // box.ply's crops as before
    EXPECT_FALSE(d.pairs[3 + k].entry.T == d.pairs[k].entry.T) << k;
  }
  fs::remove_all(dir);
}

// A crop set replaces only what a crop set wrote: a folder with another pair list (a dataset
// given as --out) is refused, and so is a set whose crops would overwrite one of its scans (the
// crops of an earlier set re-cropped into that folder); rewriting a set in place is fine.
TEST(CropSet, RefusesToReplaceAPairListOrAScanItDidNotWrite) {
  const std::string dir = test::temp_path("cropset_clobber");
  const std::string scan = write_scan(dir, "box.ply");
  fs::create_directories(dir + "/dataset");
  io_write_file_atomic(dir + "/dataset/pairs.txt", "a.ply b.ply\n");
  const std::string listed = test::error_message([&] { crop_set_write({scan}, small_options(), dir + "/dataset"); });
  EXPECT_NE(listed.find(dir + "/dataset/pairs.txt exists and no crop set wrote it"), std::string::npos) << listed;
  EXPECT_EQ(io_read_file(dir + "/dataset/pairs.txt"), "a.ply b.ply\n");
  EXPECT_FALSE(fs::exists(dir + "/dataset/clouds"));  // refused before any work
  const CropSetResult first = crop_set_write({scan}, small_options(), dir + "/set");
  EXPECT_EQ(crop_set_write({scan}, small_options(), dir + "/set").pairs.size(), first.pairs.size());
  const std::string crop = dir + "/set/" + first.pairs[0].entry.source;  // set/clouds/box_0_src.ply
  const std::string bytes = io_read_file(crop);
  // The set's own crop given as a scan: box.ply's first crop would be written over it.
  const std::string self = test::error_message([&] { crop_set_write({scan, crop}, small_options(), dir + "/set"); });
  EXPECT_NE(self.find("would write " + crop + ", which is the scan " + crop), std::string::npos) << self;
  EXPECT_EQ(io_read_file(crop), bytes);
  fs::remove_all(dir);
}

// A scan that fails late in the list leaves the folder as the last run left it: every scan is
// read and cropped before the first write (new clouds beside the old pairs.txt were a set whose
// ground truth no longer matched its clouds).
TEST(CropSet, AScanThatFailsLeavesTheLastSetWhole) {
  const std::string dir = test::temp_path("cropset_atomic");
  const std::string scan = write_scan(dir, "box.ply");
  const CropSetResult first = crop_set_write({scan}, small_options(), dir + "/set");
  const std::string list = io_read_file(first.pair_list), manifest = io_read_file(first.manifest);
  const std::string cloud = io_read_file(dir + "/set/" + first.pairs[0].entry.source);
  io_write_file_atomic(dir + "/bad.ply",
                       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                       "property float y\nproperty float z\nend_header\nnan 0 0\n");
  CropSetOptions other = small_options();
  other.seed += 1;
  const std::string msg = test::error_message([&] {
    crop_set_write({scan, dir + "/bad.ply"}, other, dir + "/set");
  });
  EXPECT_NE(msg.find(dir + "/bad.ply"), std::string::npos) << msg;
  EXPECT_EQ(io_read_file(first.pair_list), list);
  EXPECT_EQ(io_read_file(first.manifest), manifest);
  EXPECT_EQ(io_read_file(dir + "/set/" + first.pairs[0].entry.source), cloud);
  EXPECT_FALSE(fs::exists(dir + "/set2/clouds"));
  EXPECT_THROW(crop_set_write({dir + "/bad.ply"}, other, dir + "/set2"), Error);
  EXPECT_FALSE(fs::exists(dir + "/set2/clouds"));  // nothing made for a set that failed
  fs::remove_all(dir);
}

// A scan far from its file's origin is cropped about its own centre, which the manifest records.
TEST(CropSet, AFarScanIsCroppedAboutItsCentreAndTheManifestSaysWhere) {
  const std::string dir = test::temp_path("cropset_far");
  const std::string scan = write_scan(dir, "box.ply");
  const Eigen::Vector3d offset(4000.5, -1000.25, 50);
  test::write_moved_double_ply(scan, dir + "/far.ply", offset);
  const CropSetResult r = crop_set_write({dir + "/far.ply"}, small_options(), dir + "/set");
  ASSERT_FALSE(r.pairs.empty());
  const PointCloud crop = cloud_read(dir + "/set/" + r.pairs[0].entry.source);
  EXPECT_LT(crop.points.cwiseAbs().maxCoeff(), 10.0f);
  const nlohmann::json m = nlohmann::json::parse(io_read_file(r.manifest));
  const Eigen::Vector3d origin(m["pairs"][0]["scan_origin"][0].get<double>(),
                               m["pairs"][0]["scan_origin"][1].get<double>(),
                               m["pairs"][0]["scan_origin"][2].get<double>());
  EXPECT_LT((origin - offset).norm(), 10.0);
  const nlohmann::json near = nlohmann::json::parse(
      io_read_file(crop_set_write({scan}, small_options(), dir + "/near").manifest));
  EXPECT_FALSE(near["pairs"][0].contains("scan_origin"));
  fs::remove_all(dir);
}

TEST(CropSet, RejectsDuplicateNamesMissingScansAndBadOptions) {
  const std::string dir = test::temp_path("cropset_bad");
  const std::string scan = write_scan(dir, "box.ply");
  fs::create_directories(dir + "/other");
  fs::copy_file(scan, dir + "/other/box.ply");
  EXPECT_THROW(crop_set_write({scan, dir + "/other/box.ply"}, small_options(), dir + "/set"), Error);
  const std::string msg = test::error_message(
      [&] { crop_set_write({dir + "/missing.ply"}, small_options(), dir + "/set"); });
  EXPECT_NE(msg.find("missing.ply"), std::string::npos) << msg;
  CropSetOptions o = small_options();
  o.per_scan = 0;
  EXPECT_THROW(crop_set_write({scan}, o, dir + "/set"), Error);
  o = small_options();
  o.crop.overlap_min = 0.9;
  EXPECT_THROW(crop_set_write({scan}, o, dir + "/set"), Error);
  EXPECT_THROW(crop_set_write({}, small_options(), dir + "/set"), Error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cotreg
