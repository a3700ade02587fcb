// Reads a point cloud by extension: .ply, .pcd, .npy, .bin (KITTI velodyne).
#pragma once

#include <string>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/cloud_coords.h"

namespace cotreg {

// The file's frame. Throws cotreg::Error for an unknown extension or any parse error (naming the
// file), and for a cloud so far from the file's origin that float32 would coarsen it
// (cloud_coords.h).
PointCloud cloud_read(const std::string& path);

// The same cloud about its own origin: cloud_read's result with a zero origin, except that a far
// cloud is re-centred on its bounding box instead of refused (cloud_coords_local).
LocalCloud cloud_read_local(const std::string& path);

}  // namespace cotreg
