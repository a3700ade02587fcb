// NumPy .npy arrays: format versions 1.0, 2.0 and 3.0, little-endian '<f4' / '<f8' (and
// '<i4' / '<i8' for index arrays), C order only.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/cloud_coords.h"

namespace cotreg {

struct NpyArray {
  std::string dtype;            // "<f4", "<f8", "<i4" or "<i8"
  std::vector<int64_t> shape;   // C order
  std::vector<double> values;   // all elements, row-major, converted to double

  int64_t numel() const;
};

// Throws cotreg::Error "<name>: <problem>" on a bad magic/header, an unsupported dtype or
// Fortran order, truncated data or (for float dtypes, unless allow_nonfinite) NaN/Inf values.
// allow_nonfinite is for reference outputs that store NaN/Inf on purpose (tests/fixtures/ot).
NpyArray npy_parse(std::string_view bytes, const std::string& name, bool allow_nonfinite = false);
NpyArray npy_read(const std::string& path, bool allow_nonfinite = false);

// A (N, 3) or (N, >3) float array as a cloud (first three columns).
// The file's frame; a cloud far from it in a float64 array is refused (cloud_coords.h).
PointCloud npy_to_cloud(const NpyArray& a, const std::string& name);
// The coordinates as stored (double), for cloud_read_local.
CloudCoords npy_to_coords(const NpyArray& a, const std::string& name);
PointCloud npy_read_cloud(const std::string& path);

// Writes a C-order array, atomically. dtype "<f4" (values rounded to float) or "<f8".
std::string npy_serialize(const std::vector<int64_t>& shape, const double* values, const std::string& dtype);
void npy_write(const std::string& path, const std::vector<int64_t>& shape, const double* values,
               const std::string& dtype = "<f8");
void npy_write(const std::string& path, const std::vector<int64_t>& shape, const float* values);

}  // namespace cotreg
