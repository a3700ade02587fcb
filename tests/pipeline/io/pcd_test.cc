#include "pipeline/io/pcd.h"

#include <gtest/gtest.h>

#include <cstring>

#include "common/check.h"

namespace cotreg {
namespace {

const char* kHeadXYZ = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";

TEST(Pcd, AsciiWithExtraFieldAndNormals) {
  const std::string s =
      "VERSION 0.7\nFIELDS x y z rgb normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4 4\nTYPE F F F U F F F\n"
      "COUNT 1 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 7 0 0 1\n-1 -2.5 0.5 8 1 0 0\n";
  const PointCloud c = pcd_parse(s, "a.pcd");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(1, 1), -2.5f);
  ASSERT_TRUE(c.has_normals());
  EXPECT_FLOAT_EQ(c.normals(1, 0), 1.0f);
}

TEST(Pcd, BinaryWithDoubleAndCountedField) {
  std::string s = "VERSION 0.7\nFIELDS x y z hist\nSIZE 8 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 3\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
  const double x = -0.125;
  const float y = 2.0f, z = 3.0f;
  const uint16_t h[3] = {1, 2, 3};
  s.append(reinterpret_cast<const char*>(&x), 8);
  s.append(reinterpret_cast<const char*>(&y), 4);
  s.append(reinterpret_cast<const char*>(&z), 4);
  s.append(reinterpret_cast<const char*>(h), 6);
  const PointCloud c = pcd_parse(s, "b.pcd");
  ASSERT_EQ(c.size(), 1);
  EXPECT_FLOAT_EQ(c.points(0, 0), -0.125f);
  EXPECT_FLOAT_EQ(c.points(0, 2), 3.0f);
}

// binary_compressed: LZF over the field-major (SoA) layout. The stream below uses a literal
// run, a back reference (x repeats) and another literal run.
TEST(Pcd, BinaryCompressedLzfDecodes) {
  const float x[2] = {1.5f, 1.5f}, y[2] = {2.f, 3.f}, z[2] = {4.f, 5.f};
  std::string lzf;
  lzf.push_back(3);  // literal of 4 bytes
  lzf.append(reinterpret_cast<const char*>(&x[0]), 4);
  lzf.push_back(static_cast<char>((2 << 5) | 0));  // back reference: length 2 + 2 = 4, offset 3 + 1 = 4
  lzf.push_back(3);
  lzf.push_back(15);  // literal of 16 bytes: y then z
  lzf.append(reinterpret_cast<const char*>(y), 8);
  lzf.append(reinterpret_cast<const char*>(z), 8);
  std::string s = std::string(kHeadXYZ) + "DATA binary_compressed\n";
  const uint32_t csize = static_cast<uint32_t>(lzf.size()), usize = 24;
  s.append(reinterpret_cast<const char*>(&csize), 4);
  s.append(reinterpret_cast<const char*>(&usize), 4);
  s += lzf;
  const PointCloud c = pcd_parse(s, "c.pcd");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(0, 0), 1.5f);
  EXPECT_FLOAT_EQ(c.points(1, 0), 1.5f);
  EXPECT_FLOAT_EQ(c.points(1, 1), 3.f);
  EXPECT_FLOAT_EQ(c.points(1, 2), 5.f);
  // A back reference before the start of the output is corrupt data, not a crash.
  std::string bad = std::string(kHeadXYZ) + "DATA binary_compressed\n";
  const std::string badlzf = std::string("\x40\x10", 2);
  const uint32_t bcs = 2;
  bad.append(reinterpret_cast<const char*>(&bcs), 4);
  bad.append(reinterpret_cast<const char*>(&usize), 4);
  bad += badlzf;
  EXPECT_THROW(pcd_parse(bad, "c.pcd"), Error);
}

TEST(Pcd, MalformedInputsRaiseErrors) {
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA binary\n" + std::string(20, '\0'), "t.pcd"), Error);  // truncated
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA ascii\n1 2 3\n", "t.pcd"), Error);                   // 1 of 2 points
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA ascii\n1 2 3\nnan 1 1\n", "t.pcd"), Error);          // NaN
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA lzma\n", "t.pcd"), Error);
  EXPECT_THROW(pcd_parse("FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 0\nDATA ascii\n", "t.pcd"), Error);        // no z
  EXPECT_THROW(pcd_parse("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nPOINTS 0\nDATA ascii\n", "t.pcd"), Error);    // SIZE count
  try {
    pcd_parse("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 2\nDATA ascii\n", "named.pcd");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("named.pcd"), std::string::npos);
  }
}

}  // namespace
}  // namespace cotreg
