#include "pipeline/io/cloud_io.h"

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/kitti.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/pcd.h"
#include "pipeline/io/ply.h"

namespace cotreg {

namespace {
CloudCoords read_coords(const std::string& path) {
  auto ends_with = [&](const char* ext) {
    const std::string e(ext);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (ends_with(".ply")) return ply_parse_coords(io_read_file(path), path);
  if (ends_with(".pcd")) return pcd_parse_coords(io_read_file(path), path);
  if (ends_with(".npy")) return npy_to_coords(npy_read(path), path);
  if (ends_with(".bin")) return cloud_coords_of(kitti_bin_read(path));
  throw Error(path + ": unknown point cloud extension (need .ply, .pcd, .npy or .bin)");
}
}  // namespace

PointCloud cloud_read(const std::string& path) {
  return cloud_coords_file_frame(read_coords(path), path);
}

LocalCloud cloud_read_local(const std::string& path) { return cloud_coords_local(read_coords(path)); }

}  // namespace cotreg
