#include "experiments/lidar/kitti_odometry.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

Eigen::Matrix4d rigid(double yaw_deg, double tx, double ty, double tz) {
  const double a = yaw_deg * M_PI / 180;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T(0, 0) = std::cos(a), T(0, 1) = -std::sin(a), T(1, 0) = std::sin(a), T(1, 1) = std::cos(a);
  T(0, 3) = tx, T(1, 3) = ty, T(2, 3) = tz;
  return T;
}

double yaw_deg(const Eigen::Matrix4d& T) { return std::atan2(T(1, 0), T(0, 0)) * 180 / M_PI; }

std::string line_3x4(const Eigen::Matrix4d& P) {
  std::string s;
  char buf[32];
  for (int k = 0; k < 12; ++k) std::snprintf(buf, sizeof buf, "%s%.12e", k ? " " : "", P(k / 4, k % 4)), s += buf;
  return s + "\n";
}

// A tiny synthetic odometry folder: sequence 08 with 3 frames (2 points each), poses and calib.
struct Layout {
  std::string root = "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_kitti";
  Eigen::Matrix4d Tr = rigid(90, 0.1, -0.2, 0.3), P[3] = {Eigen::Matrix4d::Identity(), rigid(5, 0, 0, 4), rigid(12, 1, 0, 9)};
  Layout() {
    fs::create_directories(root + "/sequences/08/velodyne");
    fs::create_directories(root + "/poses");
    std::string poses;
    for (const auto& p : P) poses += line_3x4(p);
    io_write_file_atomic(root + "/poses/08.txt", poses);
    io_write_file_atomic(root + "/sequences/08/calib.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nTr: " + line_3x4(Tr));
    for (int f = 0; f < 3; ++f) {
      const float rec[8] = {float(f), 1, 2, 0.5f, 3, float(-f), 1, 0.25f};  // x y z reflectance x 2
      io_write_file_atomic(kitti_velodyne_path(root, 8, f), std::string(reinterpret_cast<const char*>(rec), sizeof rec));
    }
  }
  ~Layout() { fs::remove_all(root); }
};

TEST(KittiOdometry, VelodynePathFollowsTheOfficialLayout) {
  EXPECT_EQ(kitti_velodyne_path("/d", 8, 14), "/d/sequences/08/velodyne/000014.bin");
  EXPECT_EQ(kitti_velodyne_path("/d", 10, 1234), "/d/sequences/10/velodyne/001234.bin");
}

TEST(KittiOdometry, RelativeTransformMapsSourceScanIntoTargetFrame) {
  const Layout L;
  // A velodyne point of frame 2, seen in the world (camera-0 of frame 0) frame, must land on the
  // same world point when mapped into frame 1 and then into the world through frame 1.
  const Eigen::Matrix4d T = kitti_velo_relative(L.P[1], L.P[2], L.Tr);
  const Eigen::Vector4d p(3, -1, 0.5, 1);
  const Eigen::Vector4d world_direct = L.P[2] * L.Tr * p;
  const Eigen::Vector4d world_via_target = L.P[1] * L.Tr * (T * p);
  EXPECT_NEAR((world_direct - world_via_target).norm(), 0.0, 1e-9);
}

TEST(KittiOdometry, ResolvesPairsAgainstTheLayoutWithPosesAndList) {
  const Layout L;
  const auto pairs = kitti_pairs_parse("# seq frame0 frame1 [T]\n08 000001 000002\n", "list");
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].target_frame, 1);
  EXPECT_EQ(pairs[0].source_frame, 2);
  EXPECT_FALSE(pairs[0].has_T);
  const auto r = kitti_resolve(L.root, pairs, "");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].entry.source, L.root + "/sequences/08/velodyne/000002.bin");
  EXPECT_EQ(r[0].entry.target, L.root + "/sequences/08/velodyne/000001.bin");
  ASSERT_TRUE(r[0].has_pose_T);
  EXPECT_NEAR((r[0].entry.T - kitti_velo_relative(L.P[1], L.P[2], L.Tr)).norm(), 0.0, 1e-9);
  const PointCloud c = cloud_read(r[0].entry.source);  // the .bin reader sees the scan
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(0, 0), 2.0f);
  EXPECT_FLOAT_EQ(c.points(1, 1), -2.0f);
  // A list transform (ICP-refined) wins over the poses, which stay available as a check.
  const Eigen::Matrix4d refined = rigid(1, 0.5, 0, 0);
  std::string line = "8 1 2";
  for (int k = 0; k < 16; ++k) line += " " + std::to_string(refined(k / 4, k % 4));
  const auto r2 = kitti_resolve(L.root, kitti_pairs_parse(line, "list"), "");
  EXPECT_NEAR((r2[0].entry.T - refined).norm(), 0.0, 1e-5);
  EXPECT_TRUE(r2[0].has_pose_T);
}

TEST(KittiOdometry, CalibGroupsPickTheSequenceRange) {
  const std::string text = "# comment\n00-02: " + line_3x4(rigid(1, 0, 0, 0)) + "03: " + line_3x4(rigid(3, 0, 0, 0)) +
                           "04-10: " + line_3x4(rigid(4, 0, 0, 0));
  EXPECT_NEAR(yaw_deg(kitti_calib_groups_tr(text, "calib", 2)), 1.0, 1e-9);
  EXPECT_NEAR(yaw_deg(kitti_calib_groups_tr(text, "calib", 3)), 3.0, 1e-9);
  EXPECT_NEAR(yaw_deg(kitti_calib_groups_tr(text, "calib", 8)), 4.0, 1e-9);
  EXPECT_THROW(kitti_calib_groups_tr(text, "calib", 11), Error);
}

TEST(KittiOdometry, SharedDataTransformsAgreeWithTheirReadme) {
  // ../shared/data/kitti_seq00_scancontext/pairs.txt was computed with the same formula from the
  // official poses; our loader must reproduce it.
  const std::string data = COTREG_DATA_DIR;
  const auto P = kitti_poses_read(data + "/kitti/poses/00.txt");
  ASSERT_EQ(P.size(), 4541u);
  const std::string calib = data + "/kitti/calib_Tr_velo_to_cam.txt";
  const Eigen::Matrix4d Tr = kitti_calib_groups_tr(io_read_file(calib), calib, 0);
  const Eigen::Matrix4d T = kitti_velo_relative(P[94], P[95], Tr);
  EXPECT_NEAR(T(0, 3), 4.7443568024e-01, 1e-6);
  EXPECT_NEAR(T(1, 3), -1.5081705228e-02, 1e-6);
  EXPECT_NEAR(T(0, 1), 2.1564695501e-02, 1e-7);
}

TEST(KittiOdometry, BadInputNamesTheFileAndLine) {
  auto expect_error = [](auto fn, const std::string& needle) {
    try {
      fn();
      ADD_FAILURE() << "no error for " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error([] { kitti_poses_parse("1 0 0 0 0 1 0 0 0 0 1\n", "poses.txt"); }, "poses.txt:1: a pose line has 12 numbers, found 11");
  expect_error([] { kitti_poses_parse("1 0 0 0 0 1 0 0 0 0 1 nan\n", "poses.txt"); }, "poses.txt:1");
  expect_error([] { kitti_poses_parse("", "poses.txt"); }, "no poses");
  expect_error([] { kitti_calib_parse_tr("P0: 1 2 3\n", "calib.txt"); }, "no 'Tr:' line");
  expect_error([] { kitti_calib_parse_tr("Tr: 1 2 3\n", "calib.txt"); }, "calib.txt:1: the Tr line has 12 numbers");
  expect_error([] { kitti_pairs_parse("08 1\n", "pairs"); }, "pairs:1: expected 'seq frame0 frame1");
  expect_error([] { kitti_pairs_parse("08 1 -2\n", "pairs"); }, "negative");
  expect_error([] { kitti_pairs_parse("08 1 2 1 0 0 0 0 1 0 0 0 0 2 0 0 0 0 1\n", "pairs"); }, "not a rigid transform");
  const Layout L;
  expect_error([&] { kitti_resolve(L.root, kitti_pairs_parse("08 1 7\n", "pairs"), ""); }, "missing scan");
  expect_error([&] { kitti_resolve(L.root, kitti_pairs_parse("09 1 2\n", "pairs"), ""); }, "missing scan");
  fs::remove(L.root + "/poses/08.txt");
  expect_error([&] { kitti_resolve(L.root, kitti_pairs_parse("08 1 2\n", "pairs"), ""); }, "has no T and no poses");
}

}  // namespace
}  // namespace cotreg
