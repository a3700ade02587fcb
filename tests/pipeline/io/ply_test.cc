#include "pipeline/io/ply.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <limits>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

template <typename T>
void put_be(std::string* s, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (int i = static_cast<int>(sizeof(T)) - 1; i >= 0; --i) s->push_back(static_cast<char>(b[i]));
}
template <typename T>
void put_le(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

TEST(Ply, AsciiWithNormalsExtraPropertiesAndFaces) {
  const std::string text =
      "ply\nformat ascii 1.0\ncomment hi\nelement vertex 2\nproperty double x\nproperty float y\n"
      "property float z\nproperty uchar red\nproperty float nx\nproperty float ny\nproperty float nz\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "1 2 3 255 0 0 1\n-4.5 5e-1 6 7 1 0 0\n3 0 1 1\n";
  const PointCloud c = ply_parse(text, "t.ply");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(1, 0), -4.5f);
  EXPECT_FLOAT_EQ(c.points(1, 1), 0.5f);
  ASSERT_TRUE(c.has_normals());
  EXPECT_FLOAT_EQ(c.normals(0, 2), 1.0f);
  EXPECT_FLOAT_EQ(c.normals(1, 0), 1.0f);
}

TEST(Ply, BinaryBigEndianMixedScalarTypes) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty short x\nproperty double y\n"
                  "property int intensity\nproperty float z\nend_header\n";
  put_be<int16_t>(&s, -3); put_be<double>(&s, 2.25); put_be<int32_t>(&s, 99); put_be<float>(&s, 1.5f);
  put_be<int16_t>(&s, 7); put_be<double>(&s, -1.0); put_be<int32_t>(&s, 1); put_be<float>(&s, 0.25f);
  const PointCloud c = ply_parse(s, "be.ply");
  ASSERT_EQ(c.size(), 2);
  EXPECT_FLOAT_EQ(c.points(0, 0), -3.0f);
  EXPECT_FLOAT_EQ(c.points(0, 1), 2.25f);
  EXPECT_FLOAT_EQ(c.points(0, 2), 1.5f);
  EXPECT_FLOAT_EQ(c.points(1, 0), 7.0f);
  EXPECT_FLOAT_EQ(c.points(1, 2), 0.25f);
  EXPECT_FALSE(c.has_normals());
}

TEST(Ply, BinaryLittleEndianSkipsElementsBeforeVertex) {
  std::string s = "ply\nformat binary_little_endian 1.0\nelement camera 1\nproperty list uchar float k\n"
                  "element vertex 1\nproperty uchar x\nproperty ushort y\nproperty uint z\nend_header\n";
  put_le<uint8_t>(&s, 2); put_le<float>(&s, 1.f); put_le<float>(&s, 2.f);
  put_le<uint8_t>(&s, 200); put_le<uint16_t>(&s, 60000); put_le<uint32_t>(&s, 4000000000u);
  const PointCloud c = ply_parse(s, "le.ply");
  ASSERT_EQ(c.size(), 1);
  EXPECT_FLOAT_EQ(c.points(0, 0), 200.f);
  EXPECT_FLOAT_EQ(c.points(0, 1), 60000.f);
  EXPECT_FLOAT_EQ(c.points(0, 2), 4.0e9f);
}

TEST(Ply, WriteReadRoundTripIsExact) {
  PointCloud c;
  c.points = test::random_points(100, 1);
  c.normals = test::random_points(100, 2);
  const std::string path = test::temp_path("rt.ply");
  ply_write(path, c);
  const PointCloud r = ply_read(path);
  std::remove(path.c_str());
  EXPECT_EQ((r.points - c.points).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ((r.normals - c.normals).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(Ply, ReadsReal3DMatchFragment) {
  const PointCloud c = ply_read(test::data_dir() + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_6.ds025.ply");
  EXPECT_EQ(c.size(), 15953);
  EXPECT_LT(c.points.col(0).cwiseAbs().maxCoeff(), 1.6f);
  EXPECT_GT(c.points.col(2).minCoeff(), 0.5f);
}

void expect_error_containing(const std::string& bytes, const std::string& needle) {
  try {
    ply_parse(bytes, "bad.ply");
    ADD_FAILURE() << "no error for: " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.ply"), std::string::npos) << e.what();
  }
}

TEST(Ply, MalformedInputsRaiseNamedErrors) {
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  expect_error_containing("PLY\n", "magic");
  expect_error_containing("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header");
  expect_error_containing(head + std::string(12, '\0'), "truncated");
  expect_error_containing("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 nan 2\n", "NaN");
  expect_error_containing("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n", "lacks x, y or z");
  expect_error_containing("ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n", "more than the file holds");
  expect_error_containing("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "unknown property type");
  std::string inf = head;
  const float vals[6] = {1, 2, 3, 4, std::numeric_limits<float>::infinity(), 6};
  inf.append(reinterpret_cast<const char*>(vals), sizeof vals);
  expect_error_containing(inf, "NaN/Inf");
  // A corrupted header quotes the bytes it read, escaped: no raw binary reaches the terminal.
  expect_error_containing("ply\nformat ascii 1.0\n\x8f\xc2\x1e property float x\nend_header\n",
                          "unknown header keyword '\\x8f\\xc2\\x1e'");
}

// An ASCII item is a line: a row with an undeclared column (an intensity the header forgot) or
// a short row is an error naming the line, where the values used to be read as one stream and
// every later vertex shifted by a value. Blank lines, CRLF and a last line without its newline
// (single-character values: 6N - 1 bytes) still read.
TEST(Ply, AsciiRowsMustHoldTheHeadersValues) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float "
      "z\nend_header\n";
  expect_error_containing(head + "0 0 0 7\n1 0 0 7\n2 0 0 7\n",
                          "bad.ply: line 8: vertex 0 has more values than the header's properties");
  expect_error_containing(head + "10 10 10\n11 10\n12 10 10\n",
                          "bad.ply: line 9 has fewer values than the header's properties");
  EXPECT_EQ(ply_parse(head + "0 1 2\n3 4 5\n6 7 8", "t.ply").size(), 3);  // 17 bytes for 9 values
  const PointCloud c = ply_parse(head + "0 1 2\r\n\n3 4 5\n6 7 8", "t.ply");
  ASSERT_EQ(c.size(), 3);
  EXPECT_EQ(c.points(1, 0), 3.f);
  EXPECT_EQ(c.points(2, 2), 8.f);
  // A face element before the vertices is read line by line too.
  const PointCloud f = ply_parse(
      "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement "
      "vertex 1\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n3 0 1 2\n9 8 7\n",
      "t.ply");
  ASSERT_EQ(f.size(), 1);
  EXPECT_EQ(f.points(0, 0), 9.f);
}

// Files written on Windows end header lines with CRLF.
TEST(Ply, HeaderWithCrlfLineEndsReads) {
  std::string s = "ply\r\nformat binary_little_endian 1.0\r\nelement vertex 1\r\nproperty float x\r\n"
                  "property float y\r\nproperty float z\r\nend_header\r\n";
  const float p[3] = {1.5f, -2.f, 3.f};
  s.append(reinterpret_cast<const char*>(p), 12);
  const PointCloud c = ply_parse(s, "crlf.ply");
  ASSERT_EQ(c.size(), 1);
  EXPECT_EQ(c.points(0, 0), 1.5f);
  EXPECT_EQ(c.points(0, 2), 3.f);
}

TEST(Ply, MissingFileNamesThePath) {
  const std::string msg = test::error_message([&] { ply_read("/nonexistent/x.ply"); });
  EXPECT_NE(msg.find("/nonexistent/x.ply"), std::string::npos);
}

}  // namespace
}  // namespace cotreg
