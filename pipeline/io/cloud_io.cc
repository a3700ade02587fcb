#include "pipeline/io/cloud_io.h"

#include "common/check.h"
#include "pipeline/io/kitti.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/pcd.h"
#include "pipeline/io/ply.h"

namespace cotreg {

PointCloud cloud_read(const std::string& path) {
  auto ends_with = [&](const char* ext) {
    const std::string e(ext);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (ends_with(".ply")) return ply_read(path);
  if (ends_with(".pcd")) return pcd_read(path);
  if (ends_with(".npy")) return npy_read_cloud(path);
  if (ends_with(".bin")) return kitti_bin_read(path);
  throw Error(path + ": unknown point cloud extension (need .ply, .pcd, .npy or .bin)");
}

}  // namespace cotreg
