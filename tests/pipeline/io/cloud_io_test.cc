#include "pipeline/io/cloud_io.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace cotreg
