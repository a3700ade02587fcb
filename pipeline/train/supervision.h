// Ground-truth supervision from a known pose: which points overlap the other cloud and which
// point pairs correspond. Used by the losses (per-point overlap BCE labels, r_o; positive /
// negative pairs of the circle losses, r_p / r_n) and by the pair generator.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/geometry/transform.h"

namespace cotreg {

struct OverlapLabels {
  std::vector<uint8_t> source;  // (N): 1 if T p_i has a target point within the radius
  std::vector<uint8_t> target;  // (M): 1 if q_j has a transformed source point within it
  double source_ratio = 0;      // mean of `source`
  double target_ratio = 0;      // mean of `target`
};

// source: (N, 3), target: (M, 3), T: p_target = T p_source; radius in metres (> 0).
OverlapLabels overlap_labels(PointsCRef source, PointsCRef target, const Transform& T, double radius);

// Every pair (i, j) with |T p_i - q_j| < radius, sorted by (i, distance, j).
std::vector<std::pair<int32_t, int32_t>> gt_correspondences(PointsCRef source, PointsCRef target,
                                                            const Transform& T, double radius);

}  // namespace cotreg
