#include "pipeline/io/kitti.h"

#include <gtest/gtest.h>

#include <limits>

#include "common/check.h"

namespace cotreg {
namespace {

TEST(KittiBin, ReadsXyzDropsReflectance) {
  const float rec[8] = {1, 2, 3, 0.5f, -4, -5, -6, 0.25f};
  const PointCloud c = kitti_bin_parse(std::string(reinterpret_cast<const char*>(rec), 32), "s.bin");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(1, 2), -6.f);
  EXPECT_FALSE(c.has_normals());
}

TEST(KittiBin, RejectsPartialRecordsAndNaN) {
  EXPECT_THROW(kitti_bin_parse(std::string(20, '\0'), "s.bin"), Error);
  const float rec[4] = {1, std::numeric_limits<float>::infinity(), 3, 0};
  EXPECT_THROW(kitti_bin_parse(std::string(reinterpret_cast<const char*>(rec), 16), "s.bin"), Error);
  // the reflectance channel is checked too (a non-finite value marks a corrupt record)
  const float refl[4] = {1, 2, 3, std::numeric_limits<float>::quiet_NaN()};
  EXPECT_THROW(kitti_bin_parse(std::string(reinterpret_cast<const char*>(refl), 16), "s.bin"), Error);
}

}  // namespace
}  // namespace cotreg
