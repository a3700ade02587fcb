// Voxel-grid subsampling. Voxel key = floor((p - anchor) / voxel_size) per coordinate, the
// anchor being the origin (as the 3DMatch .ds025 files; the default) or Open3D's
// voxel_down_sample grid (min bound - voxel / 2, in double: kOpen3d). Voxels are numbered in order of their first point
// in the input, so the output order is deterministic and follows the input order.
#pragma once

#include <cstdint>
#include <vector>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class VoxelMode {
  kBarycentre,  // mean of the voxel's points (normals: mean, renormalised)
  kFirstPoint,  // the voxel's first point in input order (reproduces the .ds025 files)
};

enum class VoxelAnchor {
  kOrigin,  // floor(p / v): reproduces the .ds025 files
  kOpen3d,  // floor((p - (min_bound - v / 2)) / v): Open3D 0.16 PointCloud::VoxelDownSample
};

struct VoxelOptions {
  double voxel_size = 0.025;  // metres, > 0
  VoxelMode mode = VoxelMode::kBarycentre;
  VoxelAnchor anchor = VoxelAnchor::kOrigin;
  void validate() const;
};

struct VoxelResult {
  PointCloud cloud;                    // (M, 3) subsampled points (+ normals if the input had them)
  std::vector<int32_t> point_to_voxel;  // (N): output row of each input point
  std::vector<int32_t> voxel_count;     // (M): input points per voxel
  std::vector<int32_t> first_index;     // (M): first input point of each voxel
};

// Throws cotreg::Error on non-finite points or a voxel index that overflows int32
// (voxel too small for the extent).
VoxelResult voxel_subsample(const PointCloud& cloud, const VoxelOptions& opts);

}  // namespace cotreg
