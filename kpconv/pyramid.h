// Neighbour pyramids for the KPConv backbone (peer-spec §1.1, §1.7, §2): both clouds of a pair
// stacked in one batch with lengths, one entry per stage s = 0 .. S-1:
//   voxel_s  = first_voxel * 2^s; stage 0 is the input as given (already voxelised),
//              stage s+1 = barycentre grid subsampling of stage s at voxel_{s+1}, per cloud;
//   radius_s = conv_radius * voxel_s (3DMatch 2.5, KITTI 4.25); sigma_s = KP_extent * voxel_s;
//   neighbors_s: radius_s neighbours of stage-s points among stage-s points (conv);
//   pools_s:     radius_s neighbours of stage-(s+1) points among stage-s points (strided conv,
//                max-pool shortcut);
//   upsamples_s: nearest stage-(s+1) point within 2 radius_s of each stage-s point (only column 0
//                is ever used by the peers, so only it is kept).
// Rows sorted by (distance, index), truncated to neighbor_limits[s] (conv and pool rows), padded
// with the shadow index (= number of support points of the stage, all clouds). Searches never
// cross clouds. Deterministic (the subsampling keeps first-point order; the searches sort).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "autograd/tensor.h"
#include "kpconv/neighbor_table.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

struct PyramidOptions {
  int num_stages = 4;              // CoFiNet / Predator / GeoTransformer 3DMatch: 4
  double first_voxel = 0.025;      // dl0, metres (3DMatch 2.5 cm; KITTI 0.30 m)
  double conv_radius = 2.5;        // in voxels (3DMatch 2.5; KITTI 4.25)
  double kp_extent = 2.0;          // sigma in voxels (both datasets)
  // Per stage, for conv and pool rows; 0 = keep every neighbour. 3DMatch values of the peers
  // (GeoTransformer demo.py, Predator issue #21); KITTI must be calibrated.
  std::vector<int> neighbor_limits = {38, 36, 36, 38};
  void validate() const;           // throws cotreg::Error

  static PyramidOptions threedmatch();  // the defaults above
  static PyramidOptions kitti();        // 0.30 m, 4.25, limits unset (0) until calibrated

  double voxel(int s) const { return first_voxel * double(int64_t(1) << s); }
  double radius(int s) const { return conv_radius * voxel(s); }
  double sigma(int s) const { return kp_extent * voxel(s); }
};

struct PyramidStage {
  ag::Tensor points;              // (n_s, 3) stacked clouds, float
  std::vector<int64_t> lengths;   // points per cloud, sum = n_s
  double voxel = 0, radius = 0, sigma = 0;
  NeighborTable neighbors;        // (n_s, H_s), shadow n_s
  NeighborTable pools;            // (n_{s+1}, P_s), shadow n_s; empty on the last stage
  NeighborTable upsamples;        // (n_s, 1), shadow n_{s+1}; empty on the last stage
};

struct Pyramid {
  std::vector<PyramidStage> stages;
  int64_t num_clouds() const { return stages.empty() ? 0 : int64_t(stages[0].lengths.size()); }
};

// clouds: the clouds of one batch (a pair: {source, target}), each (n_c, 3), finite, non-empty.
// Throws cotreg::Error naming the cloud on empty or non-finite input.
// = kpconv_pyramid_stack of kpconv_pyramid_cloud of each cloud.
Pyramid kpconv_pyramid_build(const std::vector<PointsF>& clouds, const PyramidOptions& options);

// One cloud's part of a pyramid, with cloud-local indices: searches never cross clouds, so a
// batch's pyramid is its clouds' parts stacked, and a cloud that takes part in many batches
// (the target of a rotation search) is subsampled and searched once.
struct PyramidCloud {
  std::vector<PointsF> points;              // (S): the cloud at each stage
  std::vector<RadiusNeighbors> neighbors;   // (S): stage-s points among stage-s points
  std::vector<RadiusNeighbors> pools;       // (S - 1): stage-(s+1) points among stage-s points
  std::vector<RadiusNeighbors> upsamples;   // (S - 1): stage-s points among stage-(s+1), 1 per row
};
PyramidCloud kpconv_pyramid_cloud(const PointsF& cloud, const PyramidOptions& options);
// The batch pyramid of the parts, in order (bit for bit kpconv_pyramid_build of their clouds).
Pyramid kpconv_pyramid_stack(const std::vector<const PyramidCloud*>& clouds, const PyramidOptions& options);

// ---------------------------------------------------------------- neighbour-limit calibration
// As the peers' calibrate_neighbors (Predator datasets/dataloader.py, CoFiNet preprocessing.py):
// build pyramids without limits (rows capped at hist_size), histogram the number of valid conv
// neighbours per point and stage, stop once every stage has more than samples_threshold
// samples; limit_s = number of histogram bins whose cumulative count is < keep_ratio x total.
struct NeighborCalibrationOptions {
  double keep_ratio = 0.8;          // peers: 0.8 (KPConv-PyTorch original: 0.9)
  int64_t samples_threshold = 2000; // per stage
  int hist_size = 0;                // 0: ceil(4/3 pi (5 + 1)^3) = 905, the Predator/CoFiNet value
  void validate() const;
};

struct NeighborCalibrationResult {
  std::vector<int> limits;                       // (S)
  std::vector<std::vector<int64_t>> histograms;  // (S, hist_size): points with n valid neighbours
  std::vector<int64_t> samples;                  // (S) points histogrammed per stage
  int batches_used = 0;                          // batches consumed before the threshold was met
  bool threshold_reached = false;                // false: ran out of batches first
};

// next_batch fills the clouds of the next batch (e.g. a training pair, as for
// kpconv_pyramid_build) and returns false when the data is exhausted; it is called only until the
// threshold is reached. options.neighbor_limits is ignored (calibration runs unlimited).
NeighborCalibrationResult kpconv_calibrate_neighbor_limits(
    const std::function<bool(std::vector<PointsF>&)>& next_batch, const PyramidOptions& options,
    const NeighborCalibrationOptions& calibration = {});

}  // namespace cotreg
