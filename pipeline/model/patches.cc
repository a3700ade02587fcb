#include "pipeline/model/patches.h"

#include <algorithm>
#include <numeric>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"

namespace cotreg {

Patches patches_partition(PointsCRef points, PointsCRef nodes) {
  COTREG_CHECK(nodes.rows() > 0, "patches_partition: no superpoints");
  COTREG_CHECK(points.allFinite() && nodes.allFinite(), "patches_partition: non-finite coordinates");
  Patches p;
  p.members.resize(nodes.rows());
  p.point_to_node.assign(points.rows(), 0);
  if (points.rows() == 0) return p;
  const KdTree tree(nodes);
  const KnnResult nn = knn_search(tree, points, 1);  // ties resolved by index (sorted results)
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const int32_t node = nn.indices(i, 0);
    p.point_to_node[i] = node;
    p.members[node].push_back(static_cast<int32_t>(i));
  }
  return p;
}

std::vector<int32_t> patch_truncate(const std::vector<int32_t>& members, const float* scores, int k) {
  COTREG_CHECK(k > 0, "patch_truncate: k must be > 0, got " << k);
  std::vector<int32_t> out = members;
  auto better = [&](int32_t a, int32_t b) { return scores[a] > scores[b] || (scores[a] == scores[b] && a < b); };
  if (static_cast<int>(out.size()) > k) {
    std::partial_sort(out.begin(), out.begin() + k, out.end(), better);
    out.resize(k);
  } else {
    std::sort(out.begin(), out.end(), better);
  }
  return out;
}

namespace {

// counts(a, b) = number of points of patch a (side A) with some side-B point of patch b within
// the radius; ratio = counts / |G_a|.
Eigen::MatrixXf side_ratio(PointsCRef a_points, const Patches& a, PointsCRef b_points, const Patches& b,
                           float radius2) {
  const Eigen::Index ma = static_cast<Eigen::Index>(a.members.size());
  const Eigen::Index mb = static_cast<Eigen::Index>(b.members.size());
  Eigen::MatrixXf counts = Eigen::MatrixXf::Zero(ma, mb);
  if (a_points.rows() == 0 || b_points.rows() == 0) return counts;
  const KdTree tree(b_points);
  const RadiusNeighbors nb = radius_search(tree, a_points, radius2);
  std::vector<int32_t> seen;
  for (Eigen::Index i = 0; i < a_points.rows(); ++i) {
    seen.clear();
    for (int64_t k = nb.offsets[i]; k < nb.offsets[i + 1]; ++k) seen.push_back(b.point_to_node[nb.indices[k]]);
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (int32_t node : seen) counts(a.point_to_node[i], node) += 1.0f;
  }
  for (Eigen::Index r = 0; r < ma; ++r) {
    const float size = static_cast<float>(a.members[r].size());
    if (size > 0) counts.row(r) /= size;
  }
  return counts;
}

}  // namespace

PatchOverlap patch_overlap(PointsCRef src_points, const Patches& src, PointsCRef tgt_points, const Patches& tgt,
                           const Transform& T, double radius) {
  COTREG_CHECK(radius > 0, "patch_overlap: radius must be > 0, got " << radius);
  COTREG_CHECK(static_cast<Eigen::Index>(src.point_to_node.size()) == src_points.rows() &&
                   static_cast<Eigen::Index>(tgt.point_to_node.size()) == tgt_points.rows(),
               "patch_overlap: patches do not belong to these points");
  const PointsF moved = transform_points(T, src_points);
  const float r2 = static_cast<float>(radius * radius);
  PatchOverlap out;
  out.ratio_pq = side_ratio(moved, src, tgt_points, tgt, r2);
  out.ratio_qp = side_ratio(tgt_points, tgt, moved, src, r2);
  return out;
}

std::vector<float> patch_visibility(const Patches& patches, const std::vector<uint8_t>& point_labels) {
  COTREG_CHECK(point_labels.size() == patches.point_to_node.size(),
               "patch_visibility: " << point_labels.size() << " labels for " << patches.point_to_node.size()
                                    << " points");
  std::vector<float> v(patches.members.size(), 0.0f);
  for (size_t m = 0; m < patches.members.size(); ++m) {
    if (patches.members[m].empty()) continue;
    size_t on = 0;
    for (int32_t i : patches.members[m]) on += point_labels[i];
    v[m] = static_cast<float>(on) / static_cast<float>(patches.members[m].size());
  }
  return v;
}

}  // namespace cotreg
