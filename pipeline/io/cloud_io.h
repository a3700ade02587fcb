// Reads a point cloud by extension: .ply, .pcd, .npy, .bin (KITTI velodyne).
#pragma once

#include <string>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

// Throws cotreg::Error for an unknown extension or any parse error (naming the file).
PointCloud cloud_read(const std::string& path);

}  // namespace cotreg
