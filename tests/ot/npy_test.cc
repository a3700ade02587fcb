#include "ot/npy.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "tests/error_message.h"
#include "tests/ot/fixture.h"

namespace cotreg::ot {
namespace {

TEST(Npy, ReadsFixtureShapesAndValues) {
  const std::string dir = testing::fixture_dir("paper_raw_12x10_s1");
  const Mat<double> C = npy_matrix(dir + "/Cpq.npy");
  EXPECT_EQ(C.rows(), 12);
  EXPECT_EQ(C.cols(), 10);
  EXPECT_TRUE((C.array() >= 0).all() && (C.array() <= 2).all());  // distances of unit vectors
  const Vec<double> gt = npy_vector(dir + "/gt_match.npy");      // int64 in the file
  EXPECT_EQ(gt.size(), 12);
  EXPECT_EQ(gt.minCoeff(), -1.0);
}

TEST(Npy, BadFilesThrowNamingTheFile) {
  EXPECT_THROW(npy_matrix("/nonexistent/x.npy"), Error);
  const std::string p = ::testing::TempDir() + "/not_npy.npy";
  { std::ofstream(p) << "hello, not a numpy file"; }
  const std::string msg = test::error_message([&] { npy_matrix(p); });
  EXPECT_NE(msg.find("not_npy.npy"), std::string::npos);
  const std::string dir = testing::fixture_dir("paper_raw_12x10_s1");
  EXPECT_THROW(npy_vector(dir + "/Cpq.npy"), Error);  // 2-D, not 1-D
  // a truncated copy
  std::ifstream in(dir + "/Cpq.npy", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string t = ::testing::TempDir() + "/trunc.npy";
  { std::ofstream(t, std::ios::binary) << bytes.substr(0, bytes.size() - 100); }
  EXPECT_THROW(npy_matrix(t), Error);
  std::remove(p.c_str());
  std::remove(t.c_str());
}

}  // namespace
}  // namespace cotreg::ot
