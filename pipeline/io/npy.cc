#include "pipeline/io/npy.h"

#include <cmath>
#include <cstring>

#include "common/check.h"
#include "pipeline/io/binary_util.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

// Finds the value text after 'key': in a Python dict literal (the npy header).
std::string_view dict_value(std::string_view header, std::string_view key, const std::string& name) {
  std::size_t at = std::string_view::npos;
  for (const char* q : {"'", "\""}) {
    const std::string k = std::string(q) + std::string(key) + q;
    at = header.find(k);
    if (at != std::string_view::npos) { at += k.size(); break; }
  }
  if (at == std::string_view::npos) throw Error(name + ": npy header lacks '" + std::string(key) + "'");
  at = header.find(':', at);
  if (at == std::string_view::npos) throw Error(name + ": malformed npy header near '" + std::string(key) + "'");
  ++at;
  while (at < header.size() && header[at] == ' ') ++at;
  return header.substr(at);
}

}  // namespace

int64_t NpyArray::numel() const {
  int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

NpyArray npy_parse(std::string_view bytes, const std::string& name, bool allow_nonfinite) {
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0)
    throw Error(name + ": not an npy file (bad magic)");
  const int major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_len = 0, header_start = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw Error(name + ": truncated npy header");
    uint32_t len = 0;
    std::memcpy(&len, bytes.data() + 8, 4);
    header_len = len;
    header_start = 12;
  } else {
    throw Error(name + ": unsupported npy format version " + std::to_string(major));
  }
  if (header_len > bytes.size() - header_start) throw Error(name + ": truncated npy header");
  const std::string_view header = bytes.substr(header_start, header_len);
  NpyArray a;
  // descr
  std::string_view d = dict_value(header, "descr", name);
  if (d.empty() || (d[0] != '\'' && d[0] != '"')) throw Error(name + ": npy descr is not a string (structured dtypes are not supported)");
  const std::size_t dend = d.find(d[0], 1);
  if (dend == std::string_view::npos) throw Error(name + ": malformed npy descr");
  a.dtype = std::string(d.substr(1, dend - 1));
  ScalarType t;
  if (a.dtype == "<f4") t = ScalarType::kFloat32;
  else if (a.dtype == "<f8") t = ScalarType::kFloat64;
  else if (a.dtype == "<i4") t = ScalarType::kInt32;
  else if (a.dtype == "<i8") t = ScalarType::kInt64;
  else throw Error(name + ": unsupported npy dtype '" + io_excerpt(a.dtype, 20) + "' (need <f4, <f8, <i4 or <i8)");
  // fortran_order
  const std::string_view fo = dict_value(header, "fortran_order", name);
  if (fo.substr(0, 4) == "True") throw Error(name + ": Fortran-order npy arrays are not supported");
  if (fo.substr(0, 5) != "False") throw Error(name + ": malformed npy fortran_order");
  // shape
  std::string_view s = dict_value(header, "shape", name);
  if (s.empty() || s[0] != '(') throw Error(name + ": malformed npy shape");
  const std::size_t send = s.find(')');
  if (send == std::string_view::npos) throw Error(name + ": malformed npy shape");
  for (auto tok : io_split_tokens(s.substr(1, send - 1), true)) {
    long long v = 0;
    if (tok.back() == 'L') tok.remove_suffix(1);
    if (!io_parse_int64(tok, &v) || v < 0) throw Error(name + ": bad npy shape entry '" + io_excerpt(tok, 20) + "'");
    a.shape.push_back(v);
  }
  const std::size_t esize = scalar_size(t);
  const std::size_t data_start = header_start + header_len;
  const std::size_t avail = (bytes.size() - data_start) / esize;
  unsigned long long n = 1;
  for (auto dim : a.shape) {
    if (dim != 0 && n > avail / static_cast<unsigned long long>(dim) + 1)
      throw Error(name + ": npy data truncated (shape needs more bytes than the file holds)");
    n *= static_cast<unsigned long long>(dim);
  }
  if (n > avail) throw Error(name + ": npy data truncated: " + std::to_string(avail) + " of " + std::to_string(n) + " elements");
  a.values.resize(n);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + data_start;
  for (unsigned long long i = 0; i < n; ++i) {
    const double v = scalar_decode(p + i * esize, t, false);
    if (!allow_nonfinite && !std::isfinite(v)) throw Error(name + ": npy element " + std::to_string(i) + " is NaN/Inf");
    a.values[i] = v;
  }
  return a;
}

NpyArray npy_read(const std::string& path, bool allow_nonfinite) {
  return npy_parse(io_read_file(path), path, allow_nonfinite);
}

CloudCoords npy_to_coords(const NpyArray& a, const std::string& name) {
  if (a.shape.size() != 2 || a.shape[1] < 3)
    throw Error(name + ": expected an (N, 3) or (N, >3) array, got " + std::to_string(a.shape.size()) + "-d");
  CloudCoords c;
  const int64_t n = a.shape[0], cols = a.shape[1];
  c.points.resize(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const double v = a.values[i * cols + k];
      if (std::fabs(v) > 3.0e38) throw Error(name + ": value out of float range at row " + std::to_string(i));
      c.points(i, k) = v;
    }
  return c;
}

PointCloud npy_to_cloud(const NpyArray& a, const std::string& name) {
  return cloud_coords_file_frame(npy_to_coords(a, name), name);
}

PointCloud npy_read_cloud(const std::string& path) { return npy_to_cloud(npy_read(path), path); }

std::string npy_serialize(const std::vector<int64_t>& shape, const double* values, const std::string& dtype) {
  COTREG_CHECK(dtype == "<f4" || dtype == "<f8", "npy_write: dtype must be <f4 or <f8, got " << dtype);
  std::string shape_s = "(";
  int64_t n = 1;
  for (std::size_t i = 0; i < shape.size(); ++i) {
    COTREG_CHECK(shape[i] >= 0, "npy_write: negative dimension");
    shape_s += std::to_string(shape[i]) + (shape.size() == 1 ? "," : i + 1 < shape.size() ? ", " : "");
    n *= shape[i];
  }
  shape_s += ")";
  std::string header = "{'descr': '" + dtype + "', 'fortran_order': False, 'shape': " + shape_s + ", }";
  // Pad with spaces so that magic + len + header + '\n' is a multiple of 64.
  const std::size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  COTREG_CHECK(header.size() < 65536, "npy_write: header too long");
  std::string out = "\x93NUMPY";
  out += static_cast<char>(1);
  out += static_cast<char>(0);
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>(header.size() >> 8);
  out += header;
  const std::size_t esize = dtype == "<f4" ? 4 : 8;
  const std::size_t at = out.size();
  out.resize(at + n * esize);
  for (int64_t i = 0; i < n; ++i) {
    if (esize == 4) {
      const float f = static_cast<float>(values[i]);
      std::memcpy(out.data() + at + i * 4, &f, 4);
    } else {
      std::memcpy(out.data() + at + i * 8, &values[i], 8);
    }
  }
  return out;
}

void npy_write(const std::string& path, const std::vector<int64_t>& shape, const double* values,
               const std::string& dtype) {
  io_write_file_atomic(path, npy_serialize(shape, values, dtype));
}

void npy_write(const std::string& path, const std::vector<int64_t>& shape, const float* values) {
  int64_t n = 1;
  for (auto d : shape) n *= d;
  std::vector<double> v(values, values + n);
  io_write_file_atomic(path, npy_serialize(shape, v.data(), "<f4"));
}

}  // namespace cotreg
