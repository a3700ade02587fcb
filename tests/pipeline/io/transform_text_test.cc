#include "pipeline/io/transform_text.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

TEST(TransformText, ReadsFourRowsSixteenNumbersAndLogRecords) {
  const Eigen::Matrix4d a = transform_text_parse("1 0 0 0.5\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "a.txt");
  EXPECT_DOUBLE_EQ(a(0, 3), 0.5);
  const Eigen::Matrix4d b = transform_text_parse("1 0 0 0 0 1 0 -2 0 0 1 0 0 0 0 1\n", "b.txt");
  EXPECT_DOUBLE_EQ(b(1, 3), -2.0);
  const Eigen::Matrix4d c = transform_text_parse("0 6 60\n1 0 0 3\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "c.log");  // 3DMatch record
  EXPECT_DOUBLE_EQ(c(0, 3), 3.0);
  // More than four 4-number lines: the last four are the matrix (a header row of 4 numbers above).
  const Eigen::Matrix4d d = transform_text_parse("9 9 9 9\n1 0 0 4\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "d.txt");
  EXPECT_DOUBLE_EQ(d(0, 3), 4.0);
  EXPECT_DOUBLE_EQ(d(0, 0), 1.0);
  const std::string p = test::temp_path("T.txt");
  transform_text_write(p, c);
  EXPECT_EQ(transform_text_read(p), c);
  std::remove(p.c_str());
}

TEST(TransformText, FormatRoundTripsAGeneralPoseToTenDecimals) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(1.234567891234, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() << 1.23456789012, -0.000123456789, 42.987654321;
  const Eigen::Matrix4d back = transform_text_parse(transform_text_format(T), "t.txt");
  EXPECT_LT((back - T).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(TransformText, RejectsMissingOrNonRigidLastRow) {
  EXPECT_THROW(transform_text_parse("1 2 3\n", "x.txt"), Error);
  EXPECT_THROW(transform_text_parse("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", "x.txt"), Error);
  EXPECT_THROW(transform_text_parse("1 0 0 0\n0 nan 0 0\n0 0 1 0\n0 0 0 1\n", "x.txt"), Error);
}

// A ground truth that is not rigid (scaled, sheared, garbled) is refused with the file and the
// deviation; the rounding of real files (3DMatch gt.log: up to 7e-4) is accepted.
TEST(TransformText, RejectsANonRigidTransformAndAcceptsRoundedOnes) {
  const std::string msg = test::error_message(
      [&] { transform_text_parse("2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "scaled.txt"); });
  EXPECT_NE(msg.find("scaled.txt: the transform is not rigid (deviation 3 "), std::string::npos)
      << msg;
  EXPECT_THROW(transform_text_parse("1 0.05 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "shear.txt"), Error);
  EXPECT_THROW(transform_text_parse("-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "mirror.txt"), Error);
  // 0.9987 (three-digit rounding of cos 3 deg): deviation ~1e-4, well inside the tolerance.
  const Eigen::Matrix4d r = transform_text_parse("0.9986 -0.0523 0 0\n0.0523 0.9986 0 0\n0 0 1 0\n0 0 0 1\n", "rounded.txt");
  EXPECT_DOUBLE_EQ(r(0, 0), 0.9986);
  EXPECT_NO_THROW(transform_expect_rigid(Eigen::Matrix4d::Identity(), "I"));
  EXPECT_THROW(transform_expect_rigid(2 * Eigen::Matrix4d::Identity(), "2I"), Error);
}

}  // namespace
}  // namespace cotreg
