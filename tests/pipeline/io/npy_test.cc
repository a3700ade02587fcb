#include "pipeline/io/npy.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

std::string make_npy(int major, const std::string& dict, const std::string& data) {
  std::string header = dict;
  const std::size_t pre = major == 1 ? 10 : 12;
  header.append((64 - (pre + header.size() + 1) % 64) % 64, ' ');
  header += '\n';
  std::string s = "\x93NUMPY";
  s.push_back(static_cast<char>(major));
  s.push_back(0);
  const uint32_t len = static_cast<uint32_t>(header.size());
  if (major == 1) s.append(reinterpret_cast<const char*>(&len), 2);
  else s.append(reinterpret_cast<const char*>(&len), 4);
  return s + header + data;
}

TEST(Npy, ReadsVersions1To3F4F8) {
  const float f[6] = {1, 2, 3, 4, 5, 6};
  const double d[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  const auto a = npy_parse(make_npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }",
                                    std::string(reinterpret_cast<const char*>(f), 24)), "a.npy");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a.values[5], 6.0);
  const auto b = npy_parse(make_npy(2, "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 4), }",
                                    std::string(reinterpret_cast<const char*>(d), 64)), "b.npy");
  const PointCloud c = npy_to_cloud(b, "b.npy");  // (N, >3): first three columns
  EXPECT_FLOAT_EQ(c.points(1, 0), 5.f);
  EXPECT_FLOAT_EQ(c.points(1, 2), 7.f);
  const auto v3 = npy_parse(make_npy(3, "{\"descr\": \"<f8\", \"fortran_order\": False, \"shape\": (8,), }",
                                     std::string(reinterpret_cast<const char*>(d), 64)), "c.npy");
  EXPECT_EQ(v3.shape, (std::vector<int64_t>{8}));
  EXPECT_THROW(npy_to_cloud(v3, "c.npy"), Error);
}

TEST(Npy, WriteReadRoundTrip) {
  const std::vector<double> v = {0.5, -1.25, 3e10, 7, 8, 9};
  const std::string p = test::temp_path("rt.npy");
  npy_write(p, {2, 3}, v.data(), "<f8");
  const auto a = npy_read(p);
  EXPECT_EQ(a.dtype, "<f8");
  EXPECT_EQ(a.values, v);
  const std::vector<float> fv = {1.5f, 2.5f, 3.5f};
  npy_write(p, {1, 3}, fv.data());
  const auto b = npy_read(p);
  std::remove(p.c_str());
  EXPECT_EQ(b.dtype, "<f4");
  EXPECT_EQ(b.values[2], 3.5);
  // The header is padded so that the data starts 64-byte aligned (numpy's rule).
  EXPECT_EQ(npy_serialize({2, 3}, v.data(), "<f8").size() % 64, (6 * 8) % 64);
}

// Each malformed file fails for its own reason (the message says which): the data is valid
// except in the NaN case, so no case passes by failing on something else.
void expect_npy_error(const std::string& bytes, const std::string& says) {
  try {
    npy_parse(bytes, "x.npy");
    ADD_FAILURE() << "no error; expected one saying '" << says << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("x.npy", 0), 0u) << e.what();
  }
}

// numpy writes a 1-d shape as "(8,)": "(8)" is not a tuple and numpy.load refuses it.
TEST(Npy, OneDimensionalShapeIsWrittenAsATuple) {
  const std::vector<double> v(8, 0.5);
  const std::string bytes = npy_serialize({8}, v.data(), "<f8");
  EXPECT_NE(bytes.find("'shape': (8,)"), std::string::npos) << bytes.substr(10, 60);  // the header dict
  const std::vector<double> m(6, 1.0);
  EXPECT_NE(npy_serialize({2, 3}, m.data(), "<f8").find("'shape': (2, 3)"), std::string::npos);
}

TEST(Npy, MalformedInputsRaiseErrors) {
  const float f[3] = {1, 2, 3}, nan[3] = {1, 2, std::numeric_limits<float>::quiet_NaN()};
  const std::string data(reinterpret_cast<const char*>(f), 12), bad(reinterpret_cast<const char*>(nan), 12);
  const auto npy = [](const std::string& fields, const std::string& body) { return make_npy(1, "{" + fields + "}", body); };
  expect_npy_error("\x93NUMPX", "bad magic");
  expect_npy_error(npy("'descr': '>f4', 'fortran_order': False, 'shape': (1, 3), ", data), "unsupported npy dtype '>f4'");
  expect_npy_error(npy("'descr': '<f4', 'fortran_order': True, 'shape': (1, 3), ", data), "Fortran-order npy arrays are not supported");
  expect_npy_error(npy("'descr': '<f4', 'fortran_order': Maybe, 'shape': (1, 3), ", data), "malformed npy fortran_order");
  expect_npy_error(npy("'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), ", data), "npy data truncated");
  expect_npy_error(npy("'descr': '<f4', 'fortran_order': False, 'shape': (1, 3), ", bad), "npy element 2 is NaN/Inf");
  expect_npy_error(npy("'descr': '<f4', 'fortran_order': False, 'shape': (99999999999, 99999999999), ", data), "npy data truncated");
  expect_npy_error(make_npy(4, "{}", ""), "unsupported npy format version 4");
  // The same header with the valid data parses.
  EXPECT_NO_THROW(npy_parse(npy("'descr': '<f4', 'fortran_order': False, 'shape': (1, 3), ", data), "x.npy"));
}

}  // namespace
}  // namespace cotreg
