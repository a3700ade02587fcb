#include "pipeline/train/supervision.h"

#include <algorithm>
#include <cmath>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"

namespace cotreg {
namespace {

// labels[i] = 1 when queries row i has a support point strictly within sqrt(radius2).
std::vector<uint8_t> within_radius(PointsCRef supports, PointsCRef queries, float radius2) {
  std::vector<uint8_t> labels(queries.rows(), 0);
  if (supports.rows() == 0 || queries.rows() == 0) return labels;
  const KdTree tree(supports);
  return radius_any_search(tree, queries, radius2);  // = nearest dist2 < radius2, stops at a hit
}

double mean_of(const std::vector<uint8_t>& v) {
  if (v.empty()) return 0.0;
  size_t n = 0;
  for (uint8_t x : v) n += x;
  return static_cast<double>(n) / static_cast<double>(v.size());
}

}  // namespace

OverlapLabels overlap_labels(PointsCRef source, PointsCRef target, const Transform& T, double radius) {
  COTREG_CHECK(radius > 0 && std::isfinite(radius), "overlap_labels: radius must be > 0, got " << radius);
  const PointsF moved = transform_points(T, source);
  const float r2 = static_cast<float>(radius * radius);
  OverlapLabels out;
  out.source = within_radius(target, moved, r2);
  out.target = within_radius(moved, target, r2);
  out.source_ratio = mean_of(out.source);
  out.target_ratio = mean_of(out.target);
  return out;
}

std::vector<std::pair<int32_t, int32_t>> gt_correspondences(PointsCRef source, PointsCRef target,
                                                            const Transform& T, double radius) {
  COTREG_CHECK(radius > 0 && std::isfinite(radius),
               "gt_correspondences: radius must be > 0, got " << radius);
  std::vector<std::pair<int32_t, int32_t>> pairs;
  if (source.rows() == 0 || target.rows() == 0) return pairs;
  const PointsF moved = transform_points(T, source);
  const KdTree tree(target);
  const RadiusNeighbors nb = radius_search(tree, moved, static_cast<float>(radius * radius));
  pairs.reserve(nb.indices.size());
  for (Eigen::Index i = 0; i < moved.rows(); ++i) {
    for (int64_t k = nb.offsets[i]; k < nb.offsets[i + 1]; ++k) {
      pairs.emplace_back(static_cast<int32_t>(i), nb.indices[k]);
    }
  }
  return pairs;
}

}  // namespace cotreg
