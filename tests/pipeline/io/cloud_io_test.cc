#include "pipeline/io/cloud_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/ply.h"
#include "tests/error_message.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

// One point (1, 2, 3) in every format cloud_read knows: each extension reaches its reader.
TEST(CloudIo, EachExtensionReachesItsReader) {
  const test::TempDir dir("cloud_io");
  PointCloud one;
  one.points.resize(1, 3);
  one.points << 1, 2, 3;
  ply_write(dir.file("a.ply"), one);
  io_write_file_atomic(dir.file("a.pcd"),
                       "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n");
  const float rec[4] = {1, 2, 3, 0.5f};
  io_write_file_atomic(dir.file("a.bin"), std::string(reinterpret_cast<const char*>(rec), 16));
  const float xyz[3] = {1, 2, 3};
  npy_write(dir.file("a.npy"), {1, 3}, xyz);
  for (const char* name : {"a.ply", "a.pcd", "a.bin", "a.npy"}) {
    const PointCloud c = cloud_read(dir.file(name));
    ASSERT_EQ(c.size(), 1) << name;
    EXPECT_EQ(c.points(0, 0), 1.f) << name;
    EXPECT_EQ(c.points(0, 2), 3.f) << name;
  }
  const std::string msg = test::error_message([&] { cloud_read(dir.file("a.xyz")); });
  EXPECT_NE(msg.find("a.xyz"), std::string::npos) << msg;
}

// A cloud far from its files' origin (UTM-like, float32 resolves 0.5 m there) in every format
// that can hold more than float32: each refuses it in the file's frame and reads it re-centred,
// the same in all four; KITTI's float32 .bin reads in the file's frame as before.
TEST(CloudIo, EveryFormatRefusesAFarDoubleCloudOrReadsItAboutItsCentre) {
  const test::TempDir dir("cloud_io_far");
  PointsD p(4, 3);
  p << 512345.678, 5401234.567, 321.0,   //
      512385.125, 5401230.25, 325.5,     //
      512350.0625, 5401270.875, 322.25,  //
      512360.5, 5401250.0, 330.75;
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double "
      "y\n"
      "property double z\nend_header\n";
  ply.append(reinterpret_cast<const char*>(p.data()), sizeof(double) * 12);
  io_write_file_atomic(dir.file("b.ply"), ply);
  std::string rows;
  for (int i = 0; i < 4; ++i) {
    char line[120];
    std::snprintf(line, sizeof line, "%.17g %.17g %.17g\n", p(i, 0), p(i, 1), p(i, 2));
    rows += line;
  }
  io_write_file_atomic(
      dir.file("a.ply"),
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n" +
          rows);  // text: the type names no precision
  io_write_file_atomic(dir.file("a.pcd"),
                       "FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT "
                       "1\nPOINTS 4\nDATA ascii\n" +
                           rows);
  npy_write(dir.file("a.npy"), {4, 3}, p.data(), "<f8");
  for (const char* name : {"b.ply", "a.ply", "a.pcd", "a.npy"}) {
    const std::string msg = test::error_message([&] { cloud_read(dir.file(name)); });
    EXPECT_EQ(msg.rfind(dir.file(name) + ": the coordinates reach", 0), 0u) << msg;
    const LocalCloud c = cloud_read_local(dir.file(name));
    EXPECT_LT(
        (c.origin - Eigen::Vector3d(512365.4015, 5401250.5625, 325.875)).cwiseAbs().maxCoeff(),
        1e-9)
        << name;
    const PointsD back = c.cloud.points.cast<double>().rowwise() + c.origin.transpose();
    EXPECT_LT((back - p).cwiseAbs().maxCoeff(), 4e-6) << name;  // float32 at 30 m, not at 5.4e6 m
  }
  PointCloud f;
  f.points = p.cast<float>();
  const float rec[4] = {f.points(0, 0), f.points(0, 1), f.points(0, 2), 0.5f};
  std::string bin(reinterpret_cast<const char*>(rec), 16);
  for (int i = 1; i < 4; ++i) {
    const float r[4] = {f.points(i, 0), f.points(i, 1), f.points(i, 2), 0.5f};
    bin.append(reinterpret_cast<const char*>(r), 16);
  }
  io_write_file_atomic(dir.file("a.bin"), bin);
  EXPECT_TRUE(cloud_read(dir.file("a.bin")).points == f.points);
  EXPECT_TRUE(cloud_read_local(dir.file("a.bin"))
                  .origin.isApprox(Eigen::Vector3d(512365.4015, 5401250.5625, 325.875), 1e-7));
}

}  // namespace
}  // namespace cotreg
