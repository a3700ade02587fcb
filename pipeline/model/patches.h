// Superpoint patches (paper Eq. 19): every point joins its nearest superpoint of the same
// cloud; patches are truncated to K points by overlap score; ground-truth patch overlap ratios
// (the r^j_i of the coarse circle loss) and patch visibility (Eq. 22, the coarse overlap labels).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/geometry/transform.h"

namespace cotreg {

struct Patches {
  std::vector<int32_t> point_to_node;         // (n): nearest node (ties: lowest node index)
  std::vector<std::vector<int32_t>> members;  // (m): point indices of each node, ascending
};

// points: (n, 3), nodes: (m, 3), both finite, m > 0.
Patches patches_partition(PointsCRef points, PointsCRef nodes);

// The K members with the highest score (ties: lower index first), returned in descending score
// order; all members when there are at most K.
std::vector<int32_t> patch_truncate(const std::vector<int32_t>& members, const float* scores, int k);

// Dense ratios between every source and target patch under T (p_target = T p_source):
//   ratio_pq(i, j) = |{p in G_i : min_{q in G_j} |T p - q| < radius}| / |G_i|      (r^j_i)
//   ratio_qp(j, i) = the same from the target side.
struct PatchOverlap {
  Eigen::MatrixXf ratio_pq;  // (m_p, m_q)
  Eigen::MatrixXf ratio_qp;  // (m_q, m_p)
};
PatchOverlap patch_overlap(PointsCRef src_points, const Patches& src, PointsCRef tgt_points, const Patches& tgt,
                           const Transform& T, double radius);

// Fraction of each patch's points whose label is 1 (Eq. 22 with labels = overlap_labels(r_o)).
// Empty patches get 0.
std::vector<float> patch_visibility(const Patches& patches, const std::vector<uint8_t>& point_labels);

}  // namespace cotreg
