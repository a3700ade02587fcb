#include "pipeline/io/kitti.h"

#include <cmath>
#include <cstring>

#include "common/check.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

PointCloud kitti_bin_parse(std::string_view bytes, const std::string& name) {
  if (bytes.size() % 16 != 0)
    throw Error(name + ": size " + std::to_string(bytes.size()) + " is not a multiple of 16 bytes (x y z r float32 records)");
  const Eigen::Index n = static_cast<Eigen::Index>(bytes.size() / 16);
  PointCloud c;
  c.points.resize(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    float rec[4];
    std::memcpy(rec, bytes.data() + i * 16, 16);
    for (int k = 0; k < 4; ++k)
      if (!std::isfinite(rec[k])) throw Error(name + ": record " + std::to_string(i) + " has a NaN/Inf value");
    c.points.row(i) << rec[0], rec[1], rec[2];
  }
  return c;
}

PointCloud kitti_bin_read(const std::string& path) { return kitti_bin_parse(io_read_file(path), path); }

}  // namespace cotreg
