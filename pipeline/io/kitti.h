// KITTI velodyne scans: float32 records (x, y, z, reflectance); reflectance is dropped.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

PointCloud kitti_bin_parse(std::string_view bytes, const std::string& name);
PointCloud kitti_bin_read(const std::string& path);

}  // namespace cotreg
