#include "pipeline/registration/matching.h"

#include <algorithm>
#include <cmath>
#include <cstring>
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

// Bound on |d_tile - d_exact| for |a|^2 + |b|^2 = s: float rounding of the 33-term dot product,
// of the norms and of the expansion, and of exact_dist2 itself (about 70 ulp of s; doubled).
inline float tile_tolerance(float s) { return 128.0f * std::numeric_limits<float>::epsilon() * s + 1e-30f; }

constexpr int kTileRows = 8;    // rows of a per register tile
constexpr int kTileCols = 16;   // columns of b per register tile (one AVX-512 float vector)
constexpr int kRowsPerTask = 64;

// The smallest and second-smallest value seen and the argmin (earliest index on ties).
inline void top2_push(float d, int idx, float& m1, float& m2, int& arg) {
  m2 = std::min(m2, std::max(m1, d));
  const bool lt = d < m1;
  m1 = lt ? d : m1;
  arg = lt ? idx : arg;
}

// Merges another (smallest, second smallest, argmin) triple into (m1, m2, arg); ties by index.
inline void top2_merge(float v1, float v2, int k1, float& m1, float& m2, int& arg) {
  if (v1 < m1 || (v1 == m1 && k1 >= 0 && (arg < 0 || k1 < arg))) {
    m2 = std::min({m2, v2, m1});
    m1 = v1;
    arg = k1;
  } else {
    m2 = std::min(m2, v1);
  }
}

// Exact nearest rows of X to the queries Q.row(rows[r]), r < R <= kExactRows (near ties of the
// tiled pass): distances to every row of X by the same expansion (vectorised over xt, X
// dimension-major (dim, np), norms xn with +inf padding), then exact_dist2 on the rows within
// the rounding bound of the smallest; the earliest index wins ties. x_rows: X row-major (n, dim).
// Q: row-major (., dim), nq its norms; best / best_d are indexed by the query's row. x_dup[j]:
// row j of X equals an earlier row, which wins any tie with it, so it is skipped. The R
// queries share each pass over xt, in chunks of columns that stay in L1 (each distance sums
// over d in order, as one query's whole-row pass would: the same bits, far less traffic).
constexpr int kExactRows = 8;
void nearest_exact(const float* Q, const float* nq, const Eigen::Index* rows, int R,
                   const float* xt, const float* xn, Eigen::Index n, Eigen::Index np, int dim,
                   float max_nx, const float* x_rows, const char* x_dup, int32_t* best,
                   float* best_d, std::vector<float>* buf) {
  buf->assign(static_cast<std::size_t>(R) * np, 0.0f);
  constexpr Eigen::Index kChunk = 512;
  for (Eigen::Index j0 = 0; j0 < np; j0 += kChunk) {
    const Eigen::Index j1 = std::min(np, j0 + kChunk);
    for (int d = 0; d < dim; ++d) {
      const float* xd = xt + d * np;
      for (int r = 0; r < R; ++r) {
        const float qd = Q[rows[r] * dim + d];
        float* g = buf->data() + r * np;
#pragma omp simd
        for (Eigen::Index j = j0; j < j1; ++j) g[j] += qd * xd[j];
      }
    }
  }
  for (int r = 0; r < R; ++r) {
    const Eigen::Index i = rows[r];
    const float* q = Q + i * dim;
    float* g = buf->data() + r * np;
    float m = std::numeric_limits<float>::infinity();
#pragma omp simd reduction(min : m)
    for (Eigen::Index j = 0; j < np; ++j) {
      g[j] = nq[i] + xn[j] - 2.0f * g[j];
      m = std::min(m, g[j]);
    }
    const float lim = m + tile_tolerance(nq[i] + max_nx);
    best[i] = -1;
    best_d[i] = std::numeric_limits<float>::infinity();
    for (Eigen::Index j = 0; j < n; ++j) {
      if (g[j] > lim || x_dup[j]) continue;
      const float dd = exact_dist2(q, x_rows + j * dim, dim);
      if (dd < best_d[i]) {
        best_d[i] = dd;
        best[i] = static_cast<int32_t>(j);
      }
    }
  }
}

// For each rows[k], the first of `rows` (ascending) whose descriptor is bitwise equal to it;
// `rep` gets those first rows, each once, ascending.
std::vector<Eigen::Index> first_equal_row(const FloatMatrix& x,
                                          const std::vector<Eigen::Index>& rows,
                                          std::vector<Eigen::Index>* rep) {
  const std::size_t bytes = sizeof(float) * static_cast<std::size_t>(x.cols());
  auto cmp = [&](Eigen::Index p, Eigen::Index q) {
    return std::memcmp(x.row(p).data(), x.row(q).data(), bytes);
  };
  std::vector<Eigen::Index> order = rows;
  std::sort(order.begin(), order.end(), [&](Eigen::Index p, Eigen::Index q) {
    const int c = cmp(p, q);
    return c < 0 || (c == 0 && p < q);
  });
  std::vector<Eigen::Index> first(static_cast<std::size_t>(x.rows()), -1);
  for (std::size_t k = 0; k < order.size(); ++k)
    first[order[k]] = k > 0 && cmp(order[k], order[k - 1]) == 0 ? first[order[k - 1]] : order[k];
  std::vector<Eigen::Index> out(rows.size());
  rep->clear();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    out[k] = first[rows[k]];
    if (out[k] == rows[k]) rep->push_back(rows[k]);
  }
  return out;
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
  const float inf = std::numeric_limits<float>::infinity();
  // b dimension-major and padded to whole tiles: bt(d, j) = b(j, d); padding columns have norm
  // +inf, so their distances are +inf and never win. Rows of a are padded the same way.
  const Eigen::Index nbp = (nb + kTileCols - 1) / kTileCols * kTileCols;
  std::vector<float> bt(static_cast<std::size_t>(dim) * nbp, 0.0f), norm_b(nbp, inf);
  for (Eigen::Index j = 0; j < nb; ++j) {
    for (int d = 0; d < dim; ++d) bt[d * nbp + j] = b(j, d);
    norm_b[j] = b.row(j).squaredNorm();
  }
  const Eigen::VectorXf norm_a = a.rowwise().squaredNorm();
  const float max_na = norm_a.maxCoeff(), max_nb = b.rowwise().squaredNorm().maxCoeff();
  int nthreads = 1;
#ifdef COTREG_HAVE_OPENMP
  nthreads = omp_get_max_threads();
#endif
  // One pass over all (row, column) pairs, never stored: the distance |a|^2 + |b|^2 - 2 a.b of
  // an 8 x 16 register tile, and per row and per column the smallest and second-smallest value
  // and the argmin (earliest index on ties). Where the two are further apart than the rounding
  // bound the argmin is the exact nearest neighbour; otherwise (a near tie) the row or column is
  // decided by a direct scan with exact_dist2. Column statistics are per thread, merged exactly,
  // so the result does not depend on the thread count (and equals knn_search_brute's).
  std::vector<Eigen::VectorXf> cm1(nthreads, Eigen::VectorXf::Constant(nbp, inf)), cm2 = cm1;
  std::vector<Eigen::VectorXi> carg(nthreads, Eigen::VectorXi::Constant(nbp, -1));
  std::vector<float> row_m1(na), row_m2(na);
  std::vector<int> row_arg(na);
  const Eigen::Index ntasks = (na + kRowsPerTask - 1) / kRowsPerTask;
#pragma omp parallel
  {
    int tid = 0;
#ifdef COTREG_HAVE_OPENMP
    tid = omp_get_thread_num();
#endif
    float* c1 = cm1[tid].data();
    float* c2 = cm2[tid].data();
    int* ca = carg[tid].data();
    std::vector<float> at(static_cast<std::size_t>(dim) * kTileRows);
#pragma omp for schedule(dynamic, 1)
    for (Eigen::Index task = 0; task < ntasks; ++task) {
      const Eigen::Index t0 = task * kRowsPerTask, t1 = std::min<Eigen::Index>(na, t0 + kRowsPerTask);
      for (Eigen::Index i0 = t0; i0 < t1; i0 += kTileRows) {
        float na_t[kTileRows];
        for (int r = 0; r < kTileRows; ++r) {  // the tile's rows, dimension-major
          const Eigen::Index i = i0 + r;
          const bool real = i < t1;
          na_t[r] = real ? norm_a(i) : inf;
          for (int d = 0; d < dim; ++d) at[d * kTileRows + r] = real ? a(i, d) : 0.0f;
        }
        float r1[kTileRows][kTileCols], r2[kTileRows][kTileCols];
        int ra[kTileRows][kTileCols];
        for (int r = 0; r < kTileRows; ++r)
          for (int c = 0; c < kTileCols; ++c) {
            r1[r][c] = r2[r][c] = inf;
            ra[r][c] = -1;
          }
        for (Eigen::Index j0 = 0; j0 < nbp; j0 += kTileCols) {
          float acc[kTileRows][kTileCols] = {};
          for (int d = 0; d < dim; ++d) {
            const float* bd = bt.data() + d * nbp + j0;
            const float* ad = at.data() + d * kTileRows;
            for (int r = 0; r < kTileRows; ++r) {
#pragma omp simd
              for (int c = 0; c < kTileCols; ++c) acc[r][c] += ad[r] * bd[c];
            }
          }
          const float* nbj = norm_b.data() + j0;
          for (int r = 0; r < kTileRows; ++r) {
            const int i = static_cast<int>(i0 + r);
#pragma omp simd
            for (int c = 0; c < kTileCols; ++c) {
              const float dist = na_t[r] + nbj[c] - 2.0f * acc[r][c];
              acc[r][c] = dist;
              top2_push(dist, static_cast<int>(j0 + c), r1[r][c], r2[r][c], ra[r][c]);
            }
            if (i >= t1) continue;
#pragma omp simd
            for (int c = 0; c < kTileCols; ++c) top2_push(acc[r][c], i, c1[j0 + c], c2[j0 + c], ca[j0 + c]);
          }
        }
        for (int r = 0; r < kTileRows && i0 + r < t1; ++r) {  // merge the 16 lanes of each row
          float m1 = inf, m2 = inf;
          int arg = -1;
          for (int c = 0; c < kTileCols; ++c) top2_merge(r1[r][c], r2[r][c], ra[r][c], m1, m2, arg);
          row_m1[i0 + r] = m1;
          row_m2[i0 + r] = m2;
          row_arg[i0 + r] = arg;
        }
      }
    }
  }
  std::vector<Eigen::Index> amb_rows, amb_cols;
  for (Eigen::Index i = 0; i < na; ++i) {
    if (row_arg[i] < 0 || row_m2[i] - row_m1[i] <= tile_tolerance(norm_a(i) + max_nb)) {
      amb_rows.push_back(i);
      continue;
    }
    out.src_to_tgt[i] = row_arg[i];
    out.src_dist2[i] = exact_dist2(a.row(i).data(), b.row(row_arg[i]).data(), dim);
  }
  for (Eigen::Index j = 0; j < nb; ++j) {
    float v1 = cm1[0](j), v2 = cm2[0](j);
    int i1 = carg[0](j);
    for (int t = 1; t < nthreads; ++t) top2_merge(cm1[t](j), cm2[t](j), carg[t](j), v1, v2, i1);
    if (i1 < 0 || v2 - v1 <= tile_tolerance(max_na + norm_b[j])) {
      amb_cols.push_back(j);
      continue;
    }
    out.tgt_to_src[j] = i1;
    out.tgt_dist2[j] = exact_dist2(b.row(j).data(), a.row(i1).data(), dim);
  }
  // Near ties: re-scored against every row / column (nearest_exact), once per distinct
  // descriptor: equal rows have the same nearest, and degenerate FPFH (points without
  // neighbours: a voxel too small for the clouds) makes many rows equal.
  auto rescore = [&](const FloatMatrix& q, const float* nq, const std::vector<Eigen::Index>& amb,
                     const float* xt, const float* xn, Eigen::Index n, Eigen::Index np,
                     float max_nx, const FloatMatrix& x, std::vector<int32_t>& best,
                     std::vector<float>& best_d) {
    if (amb.empty()) return;
    std::vector<Eigen::Index> rep, all(static_cast<std::size_t>(x.rows())), unused;
    const std::vector<Eigen::Index> first = first_equal_row(q, amb, &rep);
    std::iota(all.begin(), all.end(), Eigen::Index(0));
    const std::vector<Eigen::Index> x_first = first_equal_row(x, all, &unused);
    std::vector<char> x_dup(all.size());
    for (std::size_t j = 0; j < all.size(); ++j)
      x_dup[j] = x_first[j] != static_cast<Eigen::Index>(j);
    const std::size_t blocks = (rep.size() + kExactRows - 1) / kExactRows;
#pragma omp parallel
    {
      std::vector<float> buf;
#pragma omp for schedule(dynamic, 1)
      for (std::size_t k = 0; k < blocks; ++k) {
        const std::size_t r0 = k * kExactRows,
                          r = std::min<std::size_t>(kExactRows, rep.size() - r0);
        nearest_exact(q.data(), nq, rep.data() + r0, static_cast<int>(r), xt, xn, n, np, dim,
                      max_nx, x.data(), x_dup.data(), best.data(), best_d.data(), &buf);
      }
    }
    for (std::size_t k = 0; k < amb.size(); ++k) {
      best[amb[k]] = best[first[k]];
      best_d[amb[k]] = best_d[first[k]];
    }
  };
  rescore(a, norm_a.data(), amb_rows, bt.data(), norm_b.data(), nb, nbp, max_nb, b, out.src_to_tgt,
          out.src_dist2);
  if (!amb_cols.empty()) {
    const Eigen::Index nap = (na + kTileCols - 1) / kTileCols * kTileCols;
    std::vector<float> at(static_cast<std::size_t>(dim) * nap, 0.0f), norm_ap(nap, inf);
    for (Eigen::Index i = 0; i < na; ++i) {
      for (int d = 0; d < dim; ++d) at[d * nap + i] = a(i, d);
      norm_ap[i] = norm_a(i);
    }
    rescore(b, norm_b.data(), amb_cols, at.data(), norm_ap.data(), na, nap, max_na, a,
            out.tgt_to_src, out.tgt_dist2);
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
