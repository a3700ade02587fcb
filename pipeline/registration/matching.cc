#include "pipeline/registration/matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"

namespace cotreg {

void MatchOptions::validate() const {
  COTREG_CHECK(mutual_min_ratio >= 0 && mutual_min_ratio <= 1, "MatchOptions: mutual_min_ratio must be in [0, 1]");
  COTREG_CHECK(top_k >= 0, "MatchOptions: top_k must be >= 0");
}

namespace {

// Same accumulation as knn_search_brute's distance.
float exact_dist2(const float* a, const float* b, int dim) {
  float r = 0;
  for (int d = 0; d < dim; ++d) {
    const float diff = a[d] - b[d];
    r += diff * diff;
  }
  return r;
}

// Bound on |d_gemm - d_exact| for |a|^2 + |b|^2 = s (float rounding of the expansion, generous).
inline float gemm_tolerance(float s) { return 64.0f * std::numeric_limits<float>::epsilon() * s + 1e-30f; }

constexpr Eigen::Index kBlock = 256;

// G(r, j) = |a_r|^2 + |b_j|^2 - 2 a_r . b_j for the block's rows. G: (kBlock, nb) scratch.
void block_distances(const FloatMatrix& a, const FloatMatrix& b, const Eigen::VectorXf& norm_a, const Eigen::VectorXf& norm_b,
                     Eigen::Index r0, Eigen::Index rows, FloatMatrix* G) {
  G->topRows(rows).noalias() = a.middleRows(r0, rows) * b.transpose();
  const Eigen::Index nb = b.rows();
  for (Eigen::Index r = 0; r < rows; ++r) {
    float* g = G->row(r).data();
    const float na = norm_a(r0 + r);
    const float* nbp = norm_b.data();
#pragma omp simd
    for (Eigen::Index j = 0; j < nb; ++j) g[j] = na + nbp[j] - 2.0f * g[j];
  }
}

}  // namespace

FeatureNN features_nearest(const FloatMatrix& a, const FloatMatrix& b) {
  COTREG_CHECK(a.cols() == b.cols(), "features_nearest: feature widths differ");
  const Eigen::Index na = a.rows(), nb = b.rows();
  const int dim = static_cast<int>(a.cols());
  FeatureNN out;
  out.src_to_tgt.assign(na, -1);
  out.src_dist2.assign(na, std::numeric_limits<float>::infinity());
  out.tgt_to_src.assign(nb, -1);
  out.tgt_dist2.assign(nb, std::numeric_limits<float>::infinity());
  if (na == 0 || nb == 0) return out;
  const Eigen::Index nblocks = (na + kBlock - 1) / kBlock;
  const Eigen::VectorXf norm_a = a.rowwise().squaredNorm(), norm_b = b.rowwise().squaredNorm();
  const float max_na = norm_a.maxCoeff(), max_nb = norm_b.maxCoeff();
  int nthreads = 1;
#ifdef COTREG_HAVE_OPENMP
  nthreads = omp_get_max_threads();
#endif
  // One GEMM pass. Rows: the GEMM minimum, then every candidate within the rounding bound is
  // re-scored directly. Columns: per-thread smallest and second-smallest GEMM value and the
  // argmin (earliest row on ties); merged exactly, so the result does not depend on the threads.
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<Eigen::VectorXf> cm1(nthreads, Eigen::VectorXf::Constant(nb, inf)), cm2 = cm1;
  std::vector<Eigen::VectorXi> carg(nthreads, Eigen::VectorXi::Constant(nb, -1));
#pragma omp parallel
  {
    int tid = 0;
#ifdef COTREG_HAVE_OPENMP
    tid = omp_get_thread_num();
#endif
    float* m1 = cm1[tid].data();
    float* m2 = cm2[tid].data();
    int* arg = carg[tid].data();
    FloatMatrix G(kBlock, nb);
#pragma omp for schedule(dynamic, 1)
    for (Eigen::Index blk = 0; blk < nblocks; ++blk) {
      const Eigen::Index r0 = blk * kBlock, rows = std::min(kBlock, na - r0);
      block_distances(a, b, norm_a, norm_b, r0, rows, &G);
      for (Eigen::Index r = 0; r < rows; ++r) {
        const float* g = G.row(r).data();
        const int i = static_cast<int>(r0 + r);
        float m = inf;
#pragma omp simd reduction(min : m)
        for (Eigen::Index j = 0; j < nb; ++j) {
          const float d = g[j], c1 = m1[j];
          m = std::min(m, d);
          m2[j] = std::min(m2[j], std::max(c1, d));
          const bool lt = d < c1;
          m1[j] = lt ? d : c1;
          arg[j] = lt ? i : arg[j];
        }
        const float lim = m + gemm_tolerance(norm_a(i) + max_nb);
        for (Eigen::Index j = 0; j < nb; ++j) {
          if (g[j] > lim) continue;
          const float d = exact_dist2(a.row(i).data(), b.row(j).data(), dim);
          if (d < out.src_dist2[i] || (d == out.src_dist2[i] && j < out.src_to_tgt[i])) {
            out.src_dist2[i] = d;
            out.src_to_tgt[i] = static_cast<int32_t>(j);
          }
        }
      }
    }
  }
  std::vector<Eigen::Index> ambiguous;
  for (Eigen::Index j = 0; j < nb; ++j) {
    float v1 = cm1[0](j), v2 = cm2[0](j);
    int i1 = carg[0](j);
    for (int t = 1; t < nthreads; ++t) {
      const float w1 = cm1[t](j), w2 = cm2[t](j);
      const int k1 = carg[t](j);
      if (w1 < v1 || (w1 == v1 && k1 >= 0 && (i1 < 0 || k1 < i1))) {
        v2 = std::min({v2, w2, v1});
        v1 = w1;
        i1 = k1;
      } else {
        v2 = std::min({v2, w2, w1});
      }
    }
    if (i1 < 0 || v2 - v1 <= gemm_tolerance(max_na + norm_b(j))) {
      ambiguous.push_back(j);  // a near tie: decided by a direct scan below
      continue;
    }
    out.tgt_to_src[j] = i1;
    out.tgt_dist2[j] = exact_dist2(b.row(j).data(), a.row(i1).data(), dim);
  }
#pragma omp parallel for schedule(dynamic, 4)
  for (std::size_t k = 0; k < ambiguous.size(); ++k) {
    const Eigen::Index j = ambiguous[k];
    for (Eigen::Index i = 0; i < na; ++i) {
      const float d = exact_dist2(b.row(j).data(), a.row(i).data(), dim);
      if (d < out.tgt_dist2[j]) {  // strict: the earliest row wins ties
        out.tgt_dist2[j] = d;
        out.tgt_to_src[j] = static_cast<int32_t>(i);
      }
    }
  }
  return out;
}

MatchResult features_match(const FloatMatrix& src_feats, const FloatMatrix& tgt_feats, const MatchOptions& opts) {
  opts.validate();
  COTREG_CHECK(src_feats.cols() == tgt_feats.cols() && src_feats.cols() > 0,
               "features_match: feature widths differ (" << src_feats.cols() << " vs " << tgt_feats.cols() << ")");
  COTREG_CHECK(src_feats.allFinite() && tgt_feats.allFinite(), "features_match: NaN/Inf in features");
  MatchResult res;
  const Eigen::Index ns = src_feats.rows(), nt = tgt_feats.rows();
  if (ns == 0 || nt == 0) return res;
  const FeatureNN nn = features_nearest(src_feats, tgt_feats);
  res.num_nn = static_cast<int>(ns);
  std::vector<char> keep(ns, 1);
  if (opts.mutual) {
    int mutual = 0;
    for (Eigen::Index i = 0; i < ns; ++i) {
      keep[i] = nn.tgt_to_src[nn.src_to_tgt[i]] == i;
      mutual += keep[i];
    }
    res.num_mutual = mutual;
    if (mutual < static_cast<int>(opts.mutual_min_ratio * static_cast<double>(ns))) {  // Open3D's int() truncation
      res.mutual_fell_back = true;
      std::fill(keep.begin(), keep.end(), 1);
    }
  }
  for (Eigen::Index i = 0; i < ns; ++i) {
    if (!keep[i]) continue;
    res.corr.src.push_back(static_cast<int32_t>(i));
    res.corr.tgt.push_back(nn.src_to_tgt[i]);
    res.corr.feature_dist.push_back(std::sqrt(nn.src_dist2[i]));
  }
  if (opts.top_k > 0 && res.corr.size() > static_cast<std::size_t>(opts.top_k)) {
    std::vector<std::size_t> order(res.corr.size());
    std::iota(order.begin(), order.end(), 0);
    const auto& d = res.corr.feature_dist;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return d[a] < d[b]; });
    order.resize(opts.top_k);
    Correspondences top;
    for (std::size_t k : order) {
      top.src.push_back(res.corr.src[k]);
      top.tgt.push_back(res.corr.tgt[k]);
      top.feature_dist.push_back(res.corr.feature_dist[k]);
    }
    res.corr = std::move(top);
  }
  return res;
}

void correspondences_points(PointsCRef src, PointsCRef tgt, const Correspondences& corr, PointsF* src_out, PointsF* tgt_out) {
  const Eigen::Index k = static_cast<Eigen::Index>(corr.size());
  src_out->resize(k, 3);
  tgt_out->resize(k, 3);
  for (Eigen::Index i = 0; i < k; ++i) {
    COTREG_CHECK(corr.src[i] >= 0 && corr.src[i] < src.rows() && corr.tgt[i] >= 0 && corr.tgt[i] < tgt.rows(),
                 "correspondences_points: index out of range at " << i);
    src_out->row(i) = src.row(corr.src[i]);
    tgt_out->row(i) = tgt.row(corr.tgt[i]);
  }
}

}  // namespace cotreg
