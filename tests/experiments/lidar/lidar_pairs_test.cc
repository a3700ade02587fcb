#include "experiments/lidar/lidar_pairs.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <set>
#include <string>

#include "pipeline/geometry/transform.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/ply.h"
#include "pipeline/metrics/metrics.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

Eigen::Matrix4d rigid(double yaw_deg, double pitch_deg, double tx, double ty, double tz) {
  const double a = yaw_deg * M_PI / 180, b = pitch_deg * M_PI / 180;
  Eigen::Matrix3d Rz, Ry;
  Rz << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  Ry << std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b);
  return transform_from_rt(Rz * Ry, Eigen::Vector3d(tx, ty, tz));
}

// A source cloud and its exact image under T_orig as the target, written as PLY files.
struct PairFiles {
  std::string dir = "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_lidar_pairs";
  Eigen::Matrix4d T_orig = rigid(20, 3, 1.5, -0.4, 0.1);
  PointCloud source;
  PairFiles() {
    fs::create_directories(dir);
    source.points.resize(6, 3);
    source.points << 1, 2, 0.5, -3, 1, 0.2, 0, 0, 0, 4, -2, 1, 0.5, 0.5, -1, 2, 2, 2;
    ply_write(dir + "/s.ply", source);
    PointCloud t;
    t.points = transform_points(T_orig, source.points);
    ply_write(dir + "/t.ply", t);
  }
  ~PairFiles() { fs::remove_all(dir); }
  LidarPair pair(const std::string& key, const char* set) const {
    LidarPair p;
    p.key = key, p.set = set, p.source = dir + "/s.ply", p.target = dir + "/t.ply", p.T = T_orig;
    return p;
  }
};

TEST(LidarPairs, YawCopiesTurnOnlyTheOfficialPairsAndKeepTheirGroundTruthExact) {
  const PairFiles f;
  const std::vector<LidarPair> pairs = {f.pair("a", kLidarSetOfficial), f.pair("r", kLidarSetReference),
                                        f.pair("b", kLidarSetOfficial), f.pair("k", kLidarSetBench)};
  const std::vector<LidarPair> yaw = lidar_yaw_copies(pairs, 7);
  ASSERT_EQ(yaw.size(), 2u);
  EXPECT_EQ(yaw[0].key, "yaw/a");
  EXPECT_EQ(yaw[1].key, "yaw/b");
  for (const LidarPair& p : yaw) {
    EXPECT_EQ(p.set, kLidarSetYaw);
    EXPECT_GE(p.yaw_deg, -180.0);
    EXPECT_LT(p.yaw_deg, 180.0);
    EXPECT_TRUE(p.T_orig.isApprox(f.T_orig, 0));
    EXPECT_TRUE(transform_is_rigid(p.T));
    // The loaded source is the file's turned about z by yaw_deg; T maps it onto the target.
    PointCloud s, t;
    lidar_pair_load(p, &s, &t);
    ASSERT_EQ(s.points.rows(), 6);
    ASSERT_EQ(t.points.rows(), 6);
    const double a = p.yaw_deg * M_PI / 180;
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d q = f.source.points.row(i).transpose().cast<double>();
      const Eigen::Vector3d r = s.points.row(i).transpose().cast<double>();
      EXPECT_NEAR(r.x(), std::cos(a) * q.x() - std::sin(a) * q.y(), 1e-5) << i;
      EXPECT_NEAR(r.y(), std::sin(a) * q.x() + std::cos(a) * q.y(), 1e-5) << i;
      EXPECT_NEAR(r.z(), q.z(), 1e-6) << i;
      const Eigen::Vector3d mapped = p.T.topLeftCorner<3, 3>() * r + p.T.topRightCorner<3, 1>();
      EXPECT_NEAR((mapped - t.points.row(i).transpose().cast<double>()).norm(), 0.0, 1e-5) << i;
    }
    // The yaw shows in the GT: T differs from T_orig by |yaw| degrees.
    EXPECT_NEAR(metrics_rre_deg(p.T, p.T_orig), std::abs(p.yaw_deg), 1e-6);
  }
  // One seeded stream per entry of `pairs`: a and b differ; the same seed repeats, another does not.
  EXPECT_NE(yaw[0].yaw_deg, yaw[1].yaw_deg);
  EXPECT_EQ(lidar_yaw_copies(pairs, 7)[1].yaw_deg, yaw[1].yaw_deg);
  EXPECT_NE(lidar_yaw_copies(pairs, 8)[1].yaw_deg, yaw[1].yaw_deg);
  // The stream is the entry's index in `pairs`, not its rank among the official ones.
  const double at1 = lidar_yaw_copies({f.pair("r", kLidarSetReference), f.pair("a", kLidarSetOfficial)}, 7)[0].yaw_deg;
  EXPECT_EQ(at1, lidar_yaw_copies({f.pair("a", kLidarSetOfficial), f.pair("b", kLidarSetOfficial)}, 7)[1].yaw_deg);
  EXPECT_NE(at1, yaw[0].yaw_deg);
  // Uniform over the whole circle: both turning directions, well past 90 deg, over 32 seeds.
  double lo = 0, hi = 0;
  for (uint64_t seed = 0; seed < 32; ++seed) {
    const double y = lidar_yaw_copies(pairs, seed)[0].yaw_deg;
    lo = std::min(lo, y), hi = std::max(hi, y);
  }
  EXPECT_LT(lo, -90.0);
  EXPECT_GT(hi, 90.0);
}

TEST(LidarPairs, AnUnturnedPairLoadsTheFilesAsTheyAre) {
  const PairFiles f;
  PointCloud s, t;
  lidar_pair_load(f.pair("a", kLidarSetOfficial), &s, &t);
  EXPECT_TRUE(s.points.isApprox(f.source.points, 0));
  EXPECT_EQ(t.points.rows(), 6);
}

TEST(LidarPairs, DropOriginLeavesOutExactlyThePointsAtTheOrigin) {
  const PairFiles f;
  PointCloud c;
  c.points.resize(5, 3);
  c.points << 0, 0, 0, 1e-20f, 0, 0, 1, 2, 3, 0, 0, 0, 0, 0, -1e-3f;
  ply_write(f.dir + "/o.ply", c);
  const PointCloud kept = lidar_read(f.dir + "/o.ply", true);
  ASSERT_EQ(kept.points.rows(), 3);
  EXPECT_EQ(kept.points(0, 0), 1e-20f);
  EXPECT_EQ(kept.points(1, 2), 3.0f);
  EXPECT_EQ(kept.points(2, 2), -1e-3f);
  EXPECT_EQ(lidar_read(f.dir + "/o.ply", false).points.rows(), 5);
  // A pair marked drop_origin loads both clouds without them.
  LidarPair p = f.pair("o", kLidarSetReference);
  p.source = p.target = f.dir + "/o.ply";
  p.drop_origin = true;
  PointCloud s, t;
  lidar_pair_load(p, &s, &t);
  EXPECT_EQ(s.points.rows(), 3);
  EXPECT_EQ(t.points.rows(), 3);
}

TEST(LidarPairs, SharedDataPairsComeWithTheirSetsAndAgreeWithTheFoldersOwnTransforms) {
  nlohmann::json checks = nlohmann::json::object();
  const std::vector<LidarPair> here = lidar_pairs_here(COTREG_DATA_DIR, &checks);
  std::set<std::string> keys;
  int official = 0, reference = 0;
  for (const LidarPair& p : here) {
    keys.insert(p.key);
    EXPECT_TRUE(io_is_file(p.source)) << p.source;
    EXPECT_TRUE(io_is_file(p.target)) << p.target;
    EXPECT_TRUE(transform_is_rigid(p.T)) << p.key;
    EXPECT_FALSE(p.gt.empty());
    EXPECT_EQ(p.drop_origin, p.key.rfind("hdl32/", 0) == 0) << p.key;
    official += p.set == std::string(kLidarSetOfficial);
    reference += p.set == std::string(kLidarSetReference);
  }
  EXPECT_EQ(keys.size(), here.size());
  EXPECT_EQ(keys, (std::set<std::string>{"kitti00/000095->000094", "kitti00/000199->000198", "av2/315966265360032000.ply",
                                         "hdl32/source->target", "overlapnet/000001->000000"}))
      << "the pairs of ../shared/data changed";
  EXPECT_EQ(official, 3);
  EXPECT_EQ(reference, 2);
  // Our loader's T (poses + Tr) against kitti_seq00_scancontext/pairs.txt, for each KITTI 00 pair.
  ASSERT_EQ(checks.size(), 2u);
  for (const auto& [k, v] : checks.items()) {
    EXPECT_LT(v["vs_pairs_txt_rre_deg"].get<double>(), 1e-4) << k;
    EXPECT_LT(v["vs_pairs_txt_rte_m"].get<double>(), 1e-5) << k;
  }
  // A folder with none of them gives none.
  nlohmann::json none = nlohmann::json::object();
  EXPECT_TRUE(lidar_pairs_here("/nonexistent", &none).empty());
  EXPECT_TRUE(none.empty());
}

}  // namespace
}  // namespace cotreg
