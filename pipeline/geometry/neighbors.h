// Neighbour search over nanoflann 1.4 k-d trees, plus brute-force twins used in tests.
//
// Queries and supports are separate (N, dim) float row-major arrays, so a coarse stage can be
// searched against a fine stage (KPConv). The tree does NOT own its data: keep the support
// array alive (and unmoved) while the tree is in use. Radii are SQUARED (nanoflann's and
// KPConv-PyTorch's convention), a neighbour is inside when dist2 < radius2. Results are sorted
// by (dist2, index), so tree and brute force agree exactly.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

using IndexMatrix = Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using FloatMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Order of the neighbours in a radius-query row. Both hold the same set.
enum class RowOrder {
  kSorted,        // by (dist2, index)
  kNearestFirst,  // the nearest by (dist2, index) first, the rest in a deterministic order (no
                  // sort: for consumers that only sum over the row, e.g. FPFH)
};

class KdTree {
 public:
  // supports: (N, 3). The Ref must view storage that outlives the tree.
  explicit KdTree(PointsCRef supports, int leaf_size = 10);
  // data: (n, dim) row-major, any dim >= 1 (e.g. FPFH features, dim 33).
  KdTree(const float* data, Eigen::Index n, int dim, int leaf_size = 10);
  ~KdTree();
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  Eigen::Index size() const { return n_; }
  int dim() const { return dim_; }
  const float* data() const { return data_; }

  // One query (dim floats). Appends nothing else: *out is cleared, then holds the
  // (index, dist2) within radius (strictly), the max_neighbors nearest by (dist2, index) when
  // capped (0 = no cap), in `order`.
  void radius_query(const float* q, float radius2, int max_neighbors,
                    std::vector<std::pair<uint32_t, float>>* out, RowOrder order = RowOrder::kSorted) const;
  // The min(k, size()) nearest, sorted by (dist2, index). Returns the count written.
  int knn_query(const float* q, int k, int32_t* indices, float* dist2) const;
  // The nearest support strictly within radius by (dist2, index): the first entry of
  // radius_query's sorted row, found without collecting the row. False (nothing written) when
  // no support is within.
  bool nearest_within(const float* q, float radius2, uint32_t* index, float* dist2) const;
  // Whether some support is strictly within radius (the search stops at the first one found).
  bool any_within(const float* q, float radius2) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  const float* data_ = nullptr;
  Eigen::Index n_ = 0;
  int dim_ = 0;
};

// Compressed rows: neighbours of query q are indices[offsets[q] .. offsets[q+1]).
struct RadiusNeighbors {
  std::vector<int64_t> offsets;  // (Nq + 1)
  std::vector<int32_t> indices;
  std::vector<float> dist2;
  int max_count() const;  // longest row
};

struct KnnResult {
  IndexMatrix indices;  // (Nq, k') with k' = min(k, N)
  FloatMatrix dist2;    // (Nq, k')
};

// OpenMP over queries; identical results for any thread count.
RadiusNeighbors radius_search(const KdTree& tree, PointsCRef queries, float radius2, int max_neighbors = 0,
                              RowOrder order = RowOrder::kSorted);
// Rows of at most one entry: the nearest support strictly within the radius by (dist2, index),
// exactly radius_search(tree, queries, radius2, 1), without collecting each row's whole radius
// (KPConv's upsampling table: ~30 supports within its 2r per row, 1 kept).
RadiusNeighbors radius_nearest_search(const KdTree& tree, PointsCRef queries, float radius2);
// flags[q] = 1 when some support is strictly within sqrt(radius2) of queries row q, i.e. the
// nearest one's dist2 < radius2 (the overlap labels of pipeline/train/supervision.h).
std::vector<uint8_t> radius_any_search(const KdTree& tree, PointsCRef queries, float radius2);
// Fixed-width table (Nq, W), W = max_neighbors if > 0 else the longest row; missing slots hold
// the shadow index tree.size() (as KPConv-PyTorch's neighbors.cpp).
IndexMatrix radius_search_padded(const KdTree& tree, PointsCRef queries, float radius2, int max_neighbors = 0);
KnnResult knn_search(const KdTree& tree, PointsCRef queries, int k);
// queries: (nq, tree.dim()) row-major.
KnnResult knn_search(const KdTree& tree, const float* queries, Eigen::Index nq, int k);

// Brute-force twins (O(Nq N)); same semantics and ordering.
RadiusNeighbors radius_search_brute(PointsCRef supports, PointsCRef queries, float radius2, int max_neighbors = 0);
IndexMatrix radius_neighbors_to_padded(const RadiusNeighbors& nb, Eigen::Index num_supports, int max_neighbors = 0);
KnnResult knn_search_brute(const float* supports, Eigen::Index n, const float* queries, Eigen::Index nq, int dim, int k);

}  // namespace cotreg
