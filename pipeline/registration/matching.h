// Correspondences from descriptors: nearest neighbour in feature space (exact k-d tree),
// optional mutual filter (Open3D's CorrespondencesFromFeatures, including its fallback to the
// one-way matches when fewer than mutual_min_ratio x N_src survive), optional top-k.
#pragma once

#include <cstdint>
#include <vector>

#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

struct Correspondences {
  std::vector<int32_t> src;        // (K) source indices
  std::vector<int32_t> tgt;        // (K) target indices
  std::vector<float> feature_dist; // (K) |f_src - g_tgt| (smaller = better)
  std::size_t size() const { return src.size(); }
};

struct MatchOptions {
  bool mutual = true;
  double mutual_min_ratio = 0.1;  // Open3D 0.16: fall back to one-way matches below this fraction of N_src (0 = never)
  int top_k = 0;                  // keep the k smallest feature distances (0 = all)
  void validate() const;
};

struct MatchResult {
  Correspondences corr;     // sorted by source index (or by distance, then index, after top-k)
  int num_nn = 0;           // one-way matches (= N_src)
  int num_mutual = 0;       // mutual subset size
  bool mutual_fell_back = false;
};

// Mutual nearest neighbours in feature space, both directions at once: a blocked float GEMM
// (|f|^2 + |g|^2 - 2 f.g) proposes the best two candidates per row and per column, which are
// re-scored with the direct difference |f - g|^2 and ranked by (distance, index), as
// knn_search_brute does. Returns, per source row, its nearest target and squared distance, and
// per target row its nearest source. OpenMP over row blocks; independent of the thread count.
struct FeatureNN {
  std::vector<int32_t> src_to_tgt;  // (Ns)
  std::vector<float> src_dist2;     // (Ns)
  std::vector<int32_t> tgt_to_src;  // (Nt)
  std::vector<float> tgt_dist2;     // (Nt)
};
FeatureNN features_nearest(const FloatMatrix& src_feats, const FloatMatrix& tgt_feats);

// src_feats: (Ns, C), tgt_feats: (Nt, C) row-major.
MatchResult features_match(const FloatMatrix& src_feats, const FloatMatrix& tgt_feats, const MatchOptions& opts);

// Gathers the (K, 3) endpoint arrays of correspondences.
void correspondences_points(PointsCRef src, PointsCRef tgt, const Correspondences& corr, PointsF* src_out, PointsF* tgt_out);

}  // namespace cotreg
