#include "kpconv/kpconv_op.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "common/check.h"

namespace cotreg {
namespace {

template <typename T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Influence of kernel point k on neighbour offset dx = s_j - q; also returns r = dx - x_k, d = |r|.
template <typename T>
inline T influence(const T* dx, const T* xk, T inv_sigma, T sigma2, T* r, T* d) {
  r[0] = dx[0] - xk[0], r[1] = dx[1] - xk[1], r[2] = dx[2] - xk[2];
  const T d2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
  if (!(d2 < sigma2)) return T(0);
  *d = std::sqrt(d2);
  return T(1) - *d * inv_sigma;
}

template <typename T>
inline void axpy(T* __restrict y, T a, const T* __restrict x, int64_t n) {
  for (int64_t c = 0; c < n; ++c) y[c] += a * x[c];
}

template <typename T>
inline T dot(const T* __restrict x, const T* __restrict y, int64_t n) {
  T s = 0;
  for (int64_t c = 0; c < n; ++c) s += x[c] * y[c];
  return s;
}

// Products split into fixed blocks (independent of the thread count), each one single-threaded
// Eigen GEMM (Eigen does not nest inside an OpenMP region): bit-identical for any thread count,
// which Eigen's own threaded GEMM is not.
constexpr int64_t kRowBlock = 128;

// C (n, p) = A (n, m) * B (m, p), all row-major; B given transposed when b_transposed (B^T: (p, m)).
template <typename T>
void gemm_row_blocks(T* C, const T* A, const T* B, int64_t n, int64_t m, int64_t p,
                     bool b_transposed) {
  const int64_t blocks = (n + kRowBlock - 1) / kRowBlock;
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t b = 0; b < blocks; ++b) {
    const int64_t r0 = b * kRowBlock, nr = std::min(kRowBlock, n - r0);
    Eigen::Map<RowMat<T>> Cb(C + r0 * p, nr, p);
    Eigen::Map<const RowMat<T>> Ab(A + r0 * m, nr, m);
    if (b_transposed)
      Cb.noalias() = Ab * Eigen::Map<const RowMat<T>>(B, p, m).transpose();
    else
      Cb.noalias() = Ab * Eigen::Map<const RowMat<T>>(B, m, p);
  }
}

// C (m, p) += A^T * B with A (n, m), B (n, p) row-major: blocks of C's rows, each reducing over
// all n in one fixed order.
template <typename T>
void gemm_at_b_accumulate(T* C, const T* A, const T* B, int64_t n, int64_t m, int64_t p) {
  const int64_t blocks = (m + kRowBlock - 1) / kRowBlock;
  Eigen::Map<const RowMat<T>> Am(A, n, m), Bm(B, n, p);
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t b = 0; b < blocks; ++b) {
    const int64_t r0 = b * kRowBlock, nr = std::min(kRowBlock, m - r0);
    Eigen::Map<RowMat<T>>(C + r0 * p, nr, p).noalias() += Am.middleCols(r0, nr).transpose() * Bm;
  }
}

template <typename T>
T neighbour_scale(const KpconvGeometry<T>& g, int64_t q, const T* feats, int64_t Cin) {
  if (!g.normalize) return T(1);
  int64_t count = 0;
  for (int64_t h = 0; h < g.H; ++h) {
    const int64_t j = g.neighbors[q * g.H + h];
    if (j >= g.M) continue;
    T s = 0;
    for (int64_t c = 0; c < Cin; ++c) s += feats[j * Cin + c];
    count += s > T(0);
  }
  return T(1) / T(std::max<int64_t>(1, count));
}

}  // namespace

template <typename T>
void KpconvGeometry<T>::validate() const {
  COTREG_CHECK(N >= 0 && M >= 0 && H >= 0 && K >= 1,
               "kpconv: bad sizes N=" << N << " M=" << M << " H=" << H << " K=" << K);
  COTREG_CHECK(sigma > 0 && std::isfinite(double(sigma)), "kpconv: sigma must be > 0, got " << sigma);
  COTREG_CHECK(kernel_points, "kpconv: null kernel points");
  COTREG_CHECK(N == 0 || (queries && neighbors), "kpconv: null queries or neighbour table");
  COTREG_CHECK(M == 0 || supports, "kpconv: null supports");
  for (int64_t e = 0; e < N * H; ++e)
    COTREG_CHECK(neighbors[e] >= 0 && neighbors[e] <= M,
                 "kpconv: neighbour index " << neighbors[e] << " at row " << e / H << " outside [0, "
                                            << M << "] (M = shadow)");
}

template <typename T>
KpconvIncidence kpconv_incidence(const KpconvGeometry<T>& g) {
  KpconvIncidence inc;
  inc.offsets.assign(g.M + 1, 0);
  const int64_t NH = g.N * g.H;
  for (int64_t e = 0; e < NH; ++e)
    if (g.neighbors[e] < g.M) ++inc.offsets[g.neighbors[e] + 1];
  for (int64_t j = 0; j < g.M; ++j) inc.offsets[j + 1] += inc.offsets[j];
  inc.slots.resize(inc.offsets[g.M]);
  std::vector<int64_t> fill(inc.offsets.begin(), inc.offsets.end() - 1);
  for (int64_t e = 0; e < NH; ++e)  // increasing e: each support's list is in (q, h) order
    if (g.neighbors[e] < g.M) inc.slots[fill[g.neighbors[e]]++] = e;
  return inc;
}

template <typename T>
void kpconv_weighted_features(T* wf, T* scale, const KpconvGeometry<T>& g, const T* feats,
                              int64_t Cin) {
  const int64_t K = g.K, H = g.H, KC = K * Cin;
  const T inv_sigma = T(1) / g.sigma, sigma2 = g.sigma * g.sigma;
#pragma omp parallel for schedule(dynamic, 64)
  for (int64_t q = 0; q < g.N; ++q) {
    T* wfq = wf + q * KC;
    std::fill(wfq, wfq + KC, T(0));
    const T* pq = g.queries + q * 3;
    for (int64_t h = 0; h < H; ++h) {
      const int64_t j = g.neighbors[q * H + h];
      if (j >= g.M) continue;  // shadow: zero feature
      const T* sj = g.supports + j * 3;
      const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
      const T* fj = feats + j * Cin;
      for (int64_t k = 0; k < K; ++k) {
        T r[3], d;
        const T w = influence(dx, g.kernel_points + k * 3, inv_sigma, sigma2, r, &d);
        if (w > T(0)) axpy(wfq + k * Cin, w, fj, Cin);
      }
    }
    scale[q] = neighbour_scale(g, q, feats, Cin);
  }
}

template <typename T>
void kpconv_forward(T* out, T* wf, T* scale, const KpconvGeometry<T>& g, const T* feats,
                    const T* weights, int64_t Cin, int64_t Cout) {
  kpconv_weighted_features(wf, scale, g, feats, Cin);
  const int64_t KC = g.K * Cin;
  gemm_row_blocks(out, wf, weights, g.N, KC, Cout, false);
  Eigen::Map<RowMat<T>> O(out, g.N, Cout);
  O.array().colwise() *= Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>(scale, g.N);
}

template <typename T>
void kpconv_backward(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout, const T* wf,
                     const T* scale, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                     int64_t Cin, int64_t Cout, const KpconvIncidence* incidence) {
  const int64_t N = g.N, K = g.K, H = g.H, KC = K * Cin;
  if (N == 0) return;
  // ds = scale . dout: (N, Cout), the gradient of the unnormalised product wf @ W.
  RowMat<T> ds = Eigen::Map<const RowMat<T>>(dout, N, Cout);
  ds.array().colwise() *= Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>(scale, N);
  if (dweights) gemm_at_b_accumulate(dweights, wf, ds.data(), N, KC, Cout);
  if (!dfeats && !dqueries && !dsupports) return;
  RowMat<T> dwf(N, KC);  // ds @ W^T
  gemm_row_blocks(dwf.data(), ds.data(), weights, N, Cout, KC, true);
  const T inv_sigma = T(1) / g.sigma, sigma2 = g.sigma * g.sigma;

  if (dfeats || dsupports) {
    KpconvIncidence own;
    if (!incidence) {
      own = kpconv_incidence(g);
      incidence = &own;
    }
    const int64_t* offsets = incidence->offsets.data();
    const int64_t* slots = incidence->slots.data();
    // Gather per support j over its incidences (q, h) in increasing order: deterministic.
#pragma omp parallel for schedule(dynamic, 64)
    for (int64_t j = 0; j < g.M; ++j) {
      const T* sj = g.supports + j * 3;
      const T* fj = feats + j * Cin;
      T* dfj = dfeats ? dfeats + j * Cin : nullptr;
      T dsj[3] = {0, 0, 0};
      for (int64_t s = offsets[j]; s < offsets[j + 1]; ++s) {
        const int64_t q = slots[s] / H;
        const T* pq = g.queries + q * 3;
        const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
        const T* dwfq = dwf.data() + q * KC;
        for (int64_t k = 0; k < K; ++k) {
          T r[3], d;
          const T w = influence(dx, g.kernel_points + k * 3, inv_sigma, sigma2, r, &d);
          if (!(w > T(0))) continue;
          if (dfj) axpy(dfj, w, dwfq + k * Cin, Cin);
          if (dsupports && d > T(0)) {
            const T coef = -dot(dwfq + k * Cin, fj, Cin) * inv_sigma / d;  // dL/dw * dw/dd / d
            dsj[0] += coef * r[0], dsj[1] += coef * r[1], dsj[2] += coef * r[2];
          }
        }
      }
      if (dsupports)
        for (int c = 0; c < 3; ++c) dsupports[j * 3 + c] += dsj[c];
    }
  }

  if (dqueries) {
#pragma omp parallel for schedule(dynamic, 64)
    for (int64_t q = 0; q < N; ++q) {
      const T* pq = g.queries + q * 3;
      const T* dwfq = dwf.data() + q * KC;
      T dq[3] = {0, 0, 0};
      for (int64_t h = 0; h < H; ++h) {
        const int64_t j = g.neighbors[q * H + h];
        if (j >= g.M) continue;
        const T* sj = g.supports + j * 3;
        const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
        for (int64_t k = 0; k < K; ++k) {
          T r[3], d;
          const T w = influence(dx, g.kernel_points + k * 3, inv_sigma, sigma2, r, &d);
          if (!(w > T(0)) || !(d > T(0))) continue;
          const T coef = dot(dwfq + k * Cin, feats + j * Cin, Cin) * inv_sigma / d;  // d dx/dq = -1
          dq[0] += coef * r[0], dq[1] += coef * r[1], dq[2] += coef * r[2];
        }
      }
      for (int c = 0; c < 3; ++c) dqueries[q * 3 + c] += dq[c];
    }
  }
}

// ------------------------------------------------------------------ naive references
template <typename T>
void kpconv_forward_naive(T* out, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                          int64_t Cin, int64_t Cout) {
  for (int64_t q = 0; q < g.N; ++q) {
    const double sc = double(neighbour_scale(g, q, feats, Cin));
    for (int64_t o = 0; o < Cout; ++o) {
      double acc = 0;
      for (int64_t h = 0; h < g.H; ++h) {
        const int64_t j = g.neighbors[q * g.H + h];
        if (j == g.M) continue;
        for (int64_t k = 0; k < g.K; ++k) {
          double d2 = 0;
          for (int c = 0; c < 3; ++c) {
            const double r = double(g.supports[j * 3 + c]) - double(g.queries[q * 3 + c]) -
                             double(g.kernel_points[k * 3 + c]);
            d2 += r * r;
          }
          const double w = std::max(0.0, 1.0 - std::sqrt(d2) / double(g.sigma));
          for (int64_t c = 0; c < Cin; ++c)
            acc += w * double(feats[j * Cin + c]) * double(weights[(k * Cin + c) * Cout + o]);
        }
      }
      out[q * Cout + o] = T(sc * acc);
    }
  }
}

template <typename T>
void kpconv_backward_naive(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout,
                           const KpconvGeometry<T>& g, const T* feats, const T* weights,
                           int64_t Cin, int64_t Cout) {
  for (int64_t q = 0; q < g.N; ++q) {
    const double sc = double(neighbour_scale(g, q, feats, Cin));
    for (int64_t h = 0; h < g.H; ++h) {
      const int64_t j = g.neighbors[q * g.H + h];
      if (j == g.M) continue;
      for (int64_t k = 0; k < g.K; ++k) {
        double r[3], d2 = 0;
        for (int c = 0; c < 3; ++c) {
          r[c] = double(g.supports[j * 3 + c]) - double(g.queries[q * 3 + c]) -
                 double(g.kernel_points[k * 3 + c]);
          d2 += r[c] * r[c];
        }
        const double d = std::sqrt(d2);
        const double w = 1.0 - d / double(g.sigma);
        if (!(w > 0)) continue;
        double dldw = 0;  // dL/dw_qjk = sc * sum_{c,o} f_jc W_kco dout_qo
        for (int64_t c = 0; c < Cin; ++c) {
          double gc = 0;  // sum_o W_kco dout_qo
          for (int64_t o = 0; o < Cout; ++o) {
            const double dq = sc * double(dout[q * Cout + o]);
            gc += double(weights[(k * Cin + c) * Cout + o]) * dq;
            if (dweights) dweights[(k * Cin + c) * Cout + o] += T(w * double(feats[j * Cin + c]) * dq);
          }
          if (dfeats) dfeats[j * Cin + c] += T(w * gc);
          dldw += double(feats[j * Cin + c]) * gc;
        }
        if (d > 0) {
          for (int c = 0; c < 3; ++c) {
            const double dr = -dldw / (double(g.sigma) * d) * r[c];  // dL/d(s_j - q)
            if (dsupports) dsupports[j * 3 + c] += T(dr);
            if (dqueries) dqueries[q * 3 + c] -= T(dr);
          }
        }
      }
    }
  }
}

#define COTREG_KPCONV_INSTANTIATE(T)                                                              \
  template struct KpconvGeometry<T>;                                                              \
  template KpconvIncidence kpconv_incidence<T>(const KpconvGeometry<T>&);                         \
  template void kpconv_weighted_features<T>(T*, T*, const KpconvGeometry<T>&, const T*, int64_t); \
  template void kpconv_forward<T>(T*, T*, T*, const KpconvGeometry<T>&, const T*, const T*,       \
                                  int64_t, int64_t);                                              \
  template void kpconv_backward<T>(T*, T*, T*, T*, const T*, const T*, const T*,                  \
                                   const KpconvGeometry<T>&, const T*, const T*, int64_t, int64_t, \
                                   const KpconvIncidence*);                                       \
  template void kpconv_forward_naive<T>(T*, const KpconvGeometry<T>&, const T*, const T*, int64_t, \
                                        int64_t);                                                 \
  template void kpconv_backward_naive<T>(T*, T*, T*, T*, const T*, const KpconvGeometry<T>&,      \
                                         const T*, const T*, int64_t, int64_t);
COTREG_KPCONV_INSTANTIATE(float)
COTREG_KPCONV_INSTANTIATE(double)
#undef COTREG_KPCONV_INSTANTIATE

}  // namespace cotreg
