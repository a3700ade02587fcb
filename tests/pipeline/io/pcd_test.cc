#include "pipeline/io/pcd.h"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>

#include "common/check.h"
#include "tests/error_message.h"

namespace cotreg {
namespace {

const char* kHeadXYZ = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";

// A binary_compressed file: `header`, the DATA line, the compressed and uncompressed sizes, the LZF bytes.
std::string compressed_pcd(const std::string& header, const std::string& lzf, uint32_t uncompressed_size) {
  std::string s = header + "DATA binary_compressed\n";
  const uint32_t csize = static_cast<uint32_t>(lzf.size());
  s.append(reinterpret_cast<const char*>(&csize), 4);
  s.append(reinterpret_cast<const char*>(&uncompressed_size), 4);
  return s + lzf;
}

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
  const PointCloud c = pcd_parse(compressed_pcd(kHeadXYZ, lzf, 24), "c.pcd");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(0, 0), 1.5f);
  EXPECT_FLOAT_EQ(c.points(1, 0), 1.5f);
  EXPECT_FLOAT_EQ(c.points(1, 1), 3.f);
  EXPECT_FLOAT_EQ(c.points(1, 2), 5.f);
  // A back reference before the start of the output is corrupt data, not a crash.
  EXPECT_THROW(pcd_parse(compressed_pcd(kHeadXYZ, std::string("\x40\x10", 2), 24), "c.pcd"), Error);
}

// A back reference longer than 8 bytes: length 7 + an extra byte (LZF's long form), here 7 + 3 + 2 = 12.
TEST(Pcd, BinaryCompressedLongBackReferenceDecodes) {
  const float x = -0.75f, y[4] = {1.f, 2.f, 3.f, 4.f}, z[4] = {5.f, 6.f, 7.f, 8.f};
  std::string lzf;
  lzf.push_back(3);  // literal of 4 bytes: the first x
  lzf.append(reinterpret_cast<const char*>(&x), 4);
  lzf.push_back(static_cast<char>(7 << 5));  // long back reference ...
  lzf.push_back(3);                          // ... length 7 + 3 (+ 2 = 12 bytes: three more x)
  lzf.push_back(3);                          // offset 3 + 1 = 4
  lzf.push_back(31);                         // literal of 32 bytes: y then z
  lzf.append(reinterpret_cast<const char*>(y), 16);
  lzf.append(reinterpret_cast<const char*>(z), 16);
  const std::string head = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\nPOINTS 4\n";
  const PointCloud c = pcd_parse(compressed_pcd(head, lzf, 48), "long.pcd");
  ASSERT_EQ(c.size(), 4);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(c.points(i, 0), x) << i;
    EXPECT_EQ(c.points(i, 1), y[i]) << i;
    EXPECT_EQ(c.points(i, 2), z[i]) << i;
  }
}

// Fields with COUNT > 1 before x y z: the record (binary) and the columns (ascii) must skip all
// of their values.
TEST(Pcd, CountedFieldBeforeTheCoordinatesIsSkippedWhole) {
  std::string b = "FIELDS hist x y z\nSIZE 2 4 4 4\nTYPE U F F F\nCOUNT 3 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n";
  for (int i = 0; i < 2; ++i) {
    const uint16_t h[3] = {7, 8, 9};
    const float p[3] = {float(i) + 0.5f, -1.f, 2.f * float(i)};
    b.append(reinterpret_cast<const char*>(h), 6);
    b.append(reinterpret_cast<const char*>(p), 12);
  }
  const PointCloud cb = pcd_parse(b, "hist.pcd");
  ASSERT_EQ(cb.size(), 2);
  EXPECT_EQ(cb.points(1, 0), 1.5f);
  EXPECT_EQ(cb.points(1, 1), -1.f);
  EXPECT_EQ(cb.points(1, 2), 2.f);
  const std::string a =
      "FIELDS h x y z\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 2 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n9 9 1 2 3\n";
  const PointCloud ca = pcd_parse(a, "h.pcd");
  ASSERT_EQ(ca.size(), 1);
  EXPECT_EQ(ca.points(0, 0), 1.f);
  EXPECT_EQ(ca.points(0, 2), 3.f);
}

// Integer fields of 1 and 8 bytes, signed and unsigned, as coordinates; no POINTS line: the
// count is WIDTH x HEIGHT.
TEST(Pcd, IntegerCoordinatesOfOneAndEightBytesAndNoPointsLine) {
  std::string s = "VERSION 0.7\nFIELDS x y z w\nSIZE 1 8 8 1\nTYPE I U I U\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 2\nDATA binary\n";
  for (const int8_t x : {int8_t(-7), int8_t(100)}) {
    const uint64_t y = x < 0 ? (uint64_t(1) << 40) : 3;
    const int64_t z = x < 0 ? -(int64_t(1) << 33) : -2;
    const uint8_t w = 255;
    s.append(reinterpret_cast<const char*>(&x), 1);
    s.append(reinterpret_cast<const char*>(&y), 8);
    s.append(reinterpret_cast<const char*>(&z), 8);
    s.append(reinterpret_cast<const char*>(&w), 1);
  }
  const PointCloud c = pcd_parse(s, "ints.pcd");
  ASSERT_EQ(c.size(), 2);
  EXPECT_EQ(c.points(0, 0), -7.0f);
  EXPECT_EQ(c.points(0, 1), 1099511627776.0f);  // 2^40
  EXPECT_EQ(c.points(0, 2), -8589934592.0f);    // -2^33
  EXPECT_EQ(c.points(1, 0), 100.0f);
  EXPECT_EQ(c.points(1, 1), 3.0f);
  EXPECT_EQ(c.points(1, 2), -2.0f);
  // Neither POINTS nor WIDTH: named.
  const std::string e = test::error_message([] { pcd_parse("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nDATA ascii\n", "nocount.pcd"); });
  EXPECT_NE(e.find("nocount.pcd: header has neither POINTS nor WIDTH"), std::string::npos) << e;
}

TEST(Pcd, HeaderAndBodyDisagreementsAreErrorsNamingTheFile) {
  auto expect_error = [](const std::string& text, const char* what) {
    try {
      pcd_parse(text, "bad.pcd");
      ADD_FAILURE() << what << ": no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("bad.pcd"), std::string::npos) << what << ": " << e.what();
    }
  };
  // WIDTH x HEIGHT = 3 but POINTS 2 (and the body holds 2)
  expect_error("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n", "WIDTH x HEIGHT");
  // a point line with a fourth value
  expect_error(std::string(kHeadXYZ) + "DATA ascii\n1 2 3\n4 5 6 7\n", "extra value");
  // NaN and Inf in a binary body
  for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    std::string s = std::string(kHeadXYZ) + "DATA binary\n";
    const float p[6] = {1, 2, 3, 4, bad, 6};
    s.append(reinterpret_cast<const char*>(p), 24);
    expect_error(s, "non-finite binary value");
  }
}

// Sizes a crafted header makes overflow are errors, not wrapped numbers: POINTS x 12 bytes
// = 3 x 2^64 + 12 passed the uncompressed-size check as 12 and the reader then asked for 2^62
// points (std::bad_alloc, or a read past the buffer); WIDTH x HEIGHT wrapped to the POINTS given.
TEST(Pcd, SizesThatOverflowAreErrorsNotWrappedNumbers) {
  const std::string head =
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4611686018427387905\nHEIGHT 1\n";
  const std::string lzf =
      std::string(1, '\x0b') + std::string(12, '\0');  // a literal run of 12 bytes
  const std::string wrapped =
      test::error_message([&] { pcd_parse(compressed_pcd(head, lzf, 12), "wrap.pcd"); });
  EXPECT_EQ(wrapped,
            "wrap.pcd: binary_compressed uncompressed size 12 does not match POINTS x record size");
  const std::string area = test::error_message([&] {
    pcd_parse(
        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4611686018427387904\nHEIGHT 4\nDATA ascii\n",
        "area.pcd");
  });
  EXPECT_EQ(area, "area.pcd: WIDTH x HEIGHT = 4611686018427387904 x 4 overflows");
}

TEST(Pcd, MalformedInputsRaiseErrors) {
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA binary\n" + std::string(20, '\0'), "t.pcd"), Error);  // truncated
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA ascii\n1 2 3\n", "t.pcd"), Error);                   // 1 of 2 points
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA ascii\n1 2 3\nnan 1 1\n", "t.pcd"), Error);          // NaN
  EXPECT_THROW(pcd_parse(std::string(kHeadXYZ) + "DATA lzma\n", "t.pcd"), Error);
  EXPECT_THROW(pcd_parse("FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 0\nDATA ascii\n", "t.pcd"), Error);        // no z
  EXPECT_THROW(pcd_parse("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nPOINTS 0\nDATA ascii\n", "t.pcd"), Error);    // SIZE count
  const std::string msg = test::error_message([&] {
    pcd_parse("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 2\nDATA ascii\n",
              "named.pcd");
  });
  EXPECT_NE(msg.find("named.pcd"), std::string::npos);
}

}  // namespace
}  // namespace cotreg
