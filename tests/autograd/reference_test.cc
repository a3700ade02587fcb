#include "autograd/reference.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include "tests/temp_dir.h"

namespace cotreg::ag {
namespace {

std::string write_tmp(const std::string& name, const std::string& text) {
  static const test::TempDir dir("autograd_reference");  // removed at exit
  const std::string path = dir.file(name);
  std::ofstream(path) << text;
  return path;
}

TEST(Reference, LoadsNamedTensorsAndComparesWithTolerance) {
  Reference r = reference_load(write_tmp("ref_ok.txt", "# comment\na 2 2 2\n1 2 3 4\nb 0\n5\n"));
  EXPECT_EQ(reference_get(r, "a").shape, Shape({2, 2}));
  EXPECT_EQ(reference_get(r, "b").item(), 5.0);
  Tensor close = Tensor::from_vector({2, 2}, {1.f, 2.f, 3.f, 4.00001f});
  EXPECT_TRUE(compare_to_reference(close, reference_get(r, "a"), 1e-5).ok);
  Tensor off = Tensor::from_vector({2, 2}, {1.f, 2.f, 3.f, 4.01f});
  CompareResult c = compare_to_reference(off, reference_get(r, "a"), 1e-5);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.report.find("flat index 3"), std::string::npos) << c.report;
  EXPECT_FALSE(compare_to_reference(Tensor::zeros({4}), reference_get(r, "a"), 1.0).ok);  // shape
  EXPECT_THROW(reference_get(r, "c"), Error);
}

TEST(Reference, MalformedFilesAreClearErrors) {
  EXPECT_THROW(reference_load(write_tmp("ref_short.txt", "a 1 3\n1 2\n")), Error);
  EXPECT_THROW(reference_load(write_tmp("ref_dup.txt", "a 1 1\n1\na 1 1\n2\n")), Error);
  EXPECT_THROW(reference_load(write_tmp("ref_hdr.txt", "a x\n1\n")), Error);
  EXPECT_THROW(reference_load("/nonexistent/ref.txt"), Error);
}

}  // namespace
}  // namespace cotreg::ag
