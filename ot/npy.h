// Minimal reader of numpy .npy files (format 1.0/2.0, little-endian <f8 or <i8, C or Fortran
// order) into Eigen, for fixtures (tests/) and saved peer bundles (ot/bench/ot_compare.cc).
// Errors name the file.
#pragma once

#include "common/check.h"
#include "ot/types.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace cotreg::ot {

struct NpyArray {
  std::vector<long> shape;
  std::vector<double> data;  // row-major (C order)
};

inline NpyArray npy_read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  COTREG_CHECK(in, "npy_read: cannot open " << path);
  char magic[8];
  in.read(magic, 8);
  COTREG_CHECK(in && std::memcmp(magic, "\x93NUMPY", 6) == 0, "npy_read: " << path << " is not a .npy file");
  uint32_t hlen = 0;
  if (magic[6] == 1) {
    uint16_t h16 = 0;
    in.read(reinterpret_cast<char*>(&h16), 2);
    hlen = h16;
  } else {
    in.read(reinterpret_cast<char*>(&hlen), 4);
  }
  std::string header(hlen, ' ');
  in.read(header.data(), hlen);
  const bool f8 = header.find("'<f8'") != std::string::npos;
  const bool i8 = header.find("'<i8'") != std::string::npos;
  COTREG_CHECK(f8 || i8, "npy_read: " << path << ": only <f8 and <i8 are supported: " << header);
  const bool fortran = header.find("'fortran_order': True") != std::string::npos;
  NpyArray a;
  const auto lp = header.find('(', header.find("'shape'")), rp = header.find(')', lp);
  std::stringstream ss(header.substr(lp + 1, rp - lp - 1));
  std::string tok;
  while (std::getline(ss, tok, ','))
    if (tok.find_first_not_of(' ') != std::string::npos) a.shape.push_back(std::stol(tok));
  long n = 1;
  for (long s : a.shape) n *= s;
  a.data.resize(n);
  if (f8) {
    in.read(reinterpret_cast<char*>(a.data.data()), n * 8);
  } else {
    std::vector<int64_t> tmp(n);
    in.read(reinterpret_cast<char*>(tmp.data()), n * 8);
    for (long t = 0; t < n; ++t) a.data[t] = double(tmp[t]);
  }
  COTREG_CHECK(in, "npy_read: " << path << " is truncated");
  if (fortran && a.shape.size() == 2) {  // to C order
    std::vector<double> c(n);
    const long r = a.shape[0], k = a.shape[1];
    for (long i = 0; i < r; ++i)
      for (long j = 0; j < k; ++j) c[i * k + j] = a.data[j * r + i];
    a.data.swap(c);
  }
  return a;
}

inline Mat<double> npy_matrix(const std::string& path) {
  const NpyArray a = npy_read(path);
  COTREG_CHECK(a.shape.size() == 2, "npy_matrix: " << path << " is not 2-D");
  Mat<double> m(a.shape[0], a.shape[1]);
  for (long i = 0; i < m.rows(); ++i)
    for (long j = 0; j < m.cols(); ++j) m(i, j) = a.data[i * m.cols() + j];
  return m;
}

inline Vec<double> npy_vector(const std::string& path) {
  const NpyArray a = npy_read(path);
  COTREG_CHECK(a.shape.size() == 1, "npy_vector: " << path << " is not 1-D");
  return Eigen::Map<const Vec<double>>(a.data.data(), long(a.data.size()));
}

}  // namespace cotreg::ot
