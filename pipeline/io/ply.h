// PLY point clouds: ascii, binary_little_endian, binary_big_endian; any scalar type
// (char/uchar/short/ushort/int/uint/float/double and their int8.. float64 aliases).
// Reads the `vertex` element's x y z (and nx ny nz when all three are present); other
// vertex properties (colour, intensity, lists) and other elements (faces) are skipped.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/cloud_coords.h"

namespace cotreg {

// Throws cotreg::Error "<name>: <problem>" on any malformed, truncated or NaN/Inf input.
// The file's frame; a cloud far from it in a double or text file is refused (cloud_coords.h).
PointCloud ply_parse(std::string_view bytes, const std::string& name);
// The coordinates as decoded (double), for cloud_read_local.
CloudCoords ply_parse_coords(std::string_view bytes, const std::string& name);
PointCloud ply_read(const std::string& path);

// Writes binary little-endian float32 x y z (+ nx ny nz when present), atomically.
void ply_write(const std::string& path, const PointCloud& cloud);
std::string ply_serialize(const PointCloud& cloud);

}  // namespace cotreg
