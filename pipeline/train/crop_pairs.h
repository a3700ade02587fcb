// Self-supervised training pairs from one real scan: two overlapping crops of the same cloud,
// each subsampled on its own (randomly offset) voxel grid, with noise and independent random
// rigid motions, so the exact ground truth is known. This is how every unposed scan in
// ../shared/data (single_scans_unposed, and single frames of the posed sets) becomes training
// data; see docs/decisions.md ("Training pairs from single scans").
#pragma once

#include <cstdint>
#include <string>

#include "common/rng.h"
#include "pipeline/geometry/point_cloud.h"
#include "pipeline/geometry/transform.h"

namespace cotreg {

enum class CropSplit {
  kAnyDirection,  // slab split along a direction uniform on the sphere (objects, indoor scans)
  kHorizontal,    // direction perpendicular to z (LiDAR / upright scans: keeps ground in both)
};

struct CropPairOptions {
  // Target overlap: the fraction of the source crop that the target crop also covers, drawn
  // uniformly from [overlap_min, overlap_max]. The crops are two slabs of equal point count
  // along a random direction, sharing the middle band (see crop_pair_make).
  double overlap_min = 0.3;
  double overlap_max = 0.8;
  CropSplit split = CropSplit::kAnyDirection;
  // Independent resampling: each crop is voxel-subsampled (barycentres) on a grid shifted by
  // a uniform random offset in [0, voxel)^3. 0 disables it.
  double voxel = 0.025;
  // Gaussian noise per coordinate (metres), clipped at 3 sigma. 0 disables it.
  double noise_sigma = 0.0025;
  // Random rotation of each crop: axis uniform on the sphere, angle uniform in [0, max].
  double max_rotation_deg = 180.0;
  // Random translation of each crop, uniform in [-max, max]^3 (metres).
  double max_translation = 0.5;
  // Radius for the measured overlap (fraction of source points with a target point within it
  // under the ground truth).
  double overlap_radius = 0.0375;
  // Measure overlap_measured (default). It costs two k-d trees and two nearest-neighbour passes,
  // over half of a crop pair's time on real scans; false leaves it 0. Nothing else depends on
  // it: it draws no randomness and the too-small redraw looks only at min_points, so the pair is
  // bit-identical either way. The trainer turns it off (it never reads the measured overlap);
  // crop sets (crop_set.h) and `cotreg crops` report it.
  bool measure_overlap = true;
  // Either crop with fewer points than this is an error (scan too small for the voxel).
  int min_points = 64;

  // Throws cotreg::Error naming the bad field.
  void validate() const;
};

struct CropPair {
  PointCloud source;
  PointCloud target;
  Transform T_gt = Transform::Identity();  // p_target = T_gt p_source
  double overlap_drawn = 0;     // the overlap the split was built for
  double overlap_measured = 0;  // fraction of source points within overlap_radius of the target
                                // (0 when options.measure_overlap is off)
};

// scan: the real scan (N, 3), finite. Same (scan, options, seed) → bit-identical pair.
// Throws cotreg::Error naming `what` on an empty/non-finite scan or crops below min_points.
CropPair crop_pair_make(const PointCloud& scan, const CropPairOptions& options, uint64_t seed,
                        const std::string& what = "scan");

// crop_pair_make without the size error: false when a crop is below min_points (*out then holds
// the two crops as resampled, no noise or motion, for the caller's message); other errors throw.
// crop_pair_make is this plus the error. The trainer redraws a too-small pair from a derived seed.
bool crop_pair_try_make(const PointCloud& scan, const CropPairOptions& options, uint64_t seed,
                        const std::string& what, CropPair* out);

// A random rigid transform: rotation about a uniform axis by an angle uniform in
// [0, max_rotation_deg], translation uniform in [-max_translation, max_translation]^3.
Transform random_rigid_transform(Rng& rng, double max_rotation_deg, double max_translation);

}  // namespace cotreg
