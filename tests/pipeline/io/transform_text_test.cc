#include "pipeline/io/transform_text.h"

#include <gtest/gtest.h>

#include "common/check.h"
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
  const std::string p = test::temp_path("T.txt");
  transform_text_write(p, c);
  EXPECT_EQ(transform_text_read(p), c);
  std::remove(p.c_str());
}

TEST(TransformText, RejectsMissingOrNonRigidLastRow) {
  EXPECT_THROW(transform_text_parse("1 2 3\n", "x.txt"), Error);
  EXPECT_THROW(transform_text_parse("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", "x.txt"), Error);
  EXPECT_THROW(transform_text_parse("1 0 0 0\n0 nan 0 0\n0 0 1 0\n0 0 0 1\n", "x.txt"), Error);
}

}  // namespace
}  // namespace cotreg
