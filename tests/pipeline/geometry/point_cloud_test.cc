#include "pipeline/geometry/point_cloud.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/check.h"
#include "tests/error_message.h"

namespace cotreg {
namespace {

std::string error_of(const PointCloud& c) {
  return test::error_message([&] { point_cloud_validate(c, "cloud.ply"); });
}

// The readers refuse NaN before a cloud exists; this is the check for clouds a caller builds:
// each problem is named with the caller's name for the cloud and the offending row.
TEST(PointCloud, ValidateNamesNaNPointsNaNNormalsAndACountMismatch) {
  PointCloud c;
  c.points = PointsF::Zero(4, 3);
  EXPECT_EQ(error_of(c), "");
  c.normals = PointsF::Zero(4, 3);
  c.normals.col(2).setOnes();
  EXPECT_EQ(error_of(c), "");
  c.points(2, 1) = NAN;
  EXPECT_EQ(error_of(c), "cloud.ply: point 2 has a NaN/Inf coordinate");
  c.points(2, 1) = 0;
  c.normals(3, 0) = INFINITY;
  EXPECT_EQ(error_of(c), "cloud.ply: normal 3 has a NaN/Inf component");
  c.normals = PointsF::Zero(3, 3);
  EXPECT_EQ(error_of(c), "cloud.ply: 3 normals for 4 points");
}

}  // namespace
}  // namespace cotreg
