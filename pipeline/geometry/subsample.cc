#include "pipeline/geometry/subsample.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "common/check.h"

namespace cotreg {
namespace {

struct KeyHash {
  std::size_t operator()(const std::array<int64_t, 3>& k) const {
    uint64_t h = static_cast<uint64_t>(k[0]) * 73856093ULL;
    h ^= static_cast<uint64_t>(k[1]) * 19349663ULL + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    h ^= static_cast<uint64_t>(k[2]) * 83492791ULL + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};

}  // namespace

void VoxelOptions::validate() const {
  COTREG_CHECK(std::isfinite(voxel_size) && voxel_size > 0, "VoxelOptions: voxel_size must be > 0, got " << voxel_size);
}

VoxelResult voxel_subsample(const PointCloud& cloud, const VoxelOptions& opts) {
  opts.validate();
  point_cloud_validate(cloud, "voxel_subsample");
  const Eigen::Index n = cloud.size();
  VoxelResult res;
  res.point_to_voxel.resize(n);
  std::unordered_map<std::array<int64_t, 3>, int32_t, KeyHash> key_to_voxel;
  key_to_voxel.reserve(static_cast<std::size_t>(n / 4 + 16));
  double lo[3] = {0, 0, 0};
  if (opts.anchor == VoxelAnchor::kOpen3d && n > 0)
    for (int c = 0; c < 3; ++c) lo[c] = static_cast<double>(cloud.points.col(c).minCoeff()) - opts.voxel_size * 0.5;
  // Every voxel index must fit int64 (|q| <= 4e18): checked once on the bounding box, before any work.
  for (int c = 0; n > 0 && c < 3; ++c) {
    const double a = cloud.points.col(c).minCoeff(), b = cloud.points.col(c).maxCoeff();
    const double q = std::max(std::fabs(std::floor((a - lo[c]) / opts.voxel_size)),
                              std::fabs(std::floor((b - lo[c]) / opts.voxel_size)));
    if (q > 4.0e18) {
      std::ostringstream os;
      os << "voxel_subsample: the cloud's " << "xyz"[c] << " coordinates span [" << a << ", " << b
         << "], more than 4e18 voxels of " << opts.voxel_size << " from the grid's origin (wrong units or corrupt values?)";
      throw Error(os.str());
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    std::array<int64_t, 3> key;
    for (int c = 0; c < 3; ++c)
      key[c] = static_cast<int64_t>(std::floor((static_cast<double>(cloud.points(i, c)) - lo[c]) / opts.voxel_size));
    auto [it, inserted] = key_to_voxel.emplace(key, static_cast<int32_t>(res.first_index.size()));
    if (inserted) {
      COTREG_CHECK(res.first_index.size() < static_cast<std::size_t>(INT32_MAX), "voxel_subsample: too many voxels");
      res.first_index.push_back(static_cast<int32_t>(i));
      res.voxel_count.push_back(0);
    }
    res.point_to_voxel[i] = it->second;
    ++res.voxel_count[it->second];
  }
  const Eigen::Index m = static_cast<Eigen::Index>(res.first_index.size());
  const bool normals = cloud.has_normals();
  res.cloud.points.resize(m, 3);
  if (normals) res.cloud.normals.resize(m, 3);
  if (opts.mode == VoxelMode::kFirstPoint) {
    for (Eigen::Index v = 0; v < m; ++v) {
      res.cloud.points.row(v) = cloud.points.row(res.first_index[v]);
      if (normals) res.cloud.normals.row(v) = cloud.normals.row(res.first_index[v]);
    }
    return res;
  }
  // Barycentre: accumulate in double, in input order (deterministic).
  PointsD sum = PointsD::Zero(m, 3), nsum;
  if (normals) nsum = PointsD::Zero(m, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    sum.row(res.point_to_voxel[i]) += cloud.points.row(i).cast<double>();
    if (normals) nsum.row(res.point_to_voxel[i]) += cloud.normals.row(i).cast<double>();
  }
  for (Eigen::Index v = 0; v < m; ++v) {
    res.cloud.points.row(v) = (sum.row(v) / res.voxel_count[v]).cast<float>();
    if (normals) {
      const double len = nsum.row(v).norm();
      // Opposed normals cancel: fall back to the first point's normal.
      res.cloud.normals.row(v) = len > 1e-12 ? (nsum.row(v) / len).cast<float>().eval()
                                             : cloud.normals.row(res.first_index[v]).eval();
    }
  }
  return res;
}

}  // namespace cotreg
