// PCD (PCL) point clouds: DATA ascii, binary and binary_compressed (LZF); fields x y z are
// required (normal_x normal_y normal_z are read when all present); other fields are skipped.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/cloud_coords.h"

namespace cotreg {

// Throws cotreg::Error "<name>: <problem>" on malformed, truncated or NaN/Inf input
// (PCL's organised clouds mark invalid points with NaN: such files are rejected).
// The file's frame; a cloud far from it in a double or text file is refused (cloud_coords.h).
PointCloud pcd_parse(std::string_view bytes, const std::string& name);
// The coordinates as decoded (double), for cloud_read_local.
CloudCoords pcd_parse_coords(std::string_view bytes, const std::string& name);
PointCloud pcd_read(const std::string& path);

}  // namespace cotreg
