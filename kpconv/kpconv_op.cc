#include "kpconv/kpconv_op.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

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

// The kernel points of one geometry, laid out for for_each_influence: (K, 3) as given, and in
// float with AVX-512 also as x, y, z columns of 16 lanes (padded with +inf, which never pass).
template <typename T>
struct KernelScan {
  const T* kp = nullptr;  // (K, 3)
  int64_t K = 0;
  T inv_sigma = 0, sigma2 = 0;
  std::vector<float> x, y, z;  // ceil(K / 16) * 16 lanes; empty: scalar scan
  float bound = 0;             // sigma2 (1 + 1e-5): above any rounding of the 16-lane d2

  explicit KernelScan(const KpconvGeometry<T>& g)
      : kp(g.kernel_points), K(g.K), inv_sigma(T(1) / g.sigma), sigma2(g.sigma * g.sigma) {
#if defined(__AVX512F__)
    if constexpr (std::is_same_v<T, float>) {
      const int64_t L = (K + 15) / 16 * 16;
      x.assign(L, INFINITY), y.assign(L, INFINITY), z.assign(L, INFINITY);
      for (int64_t k = 0; k < K; ++k) x[k] = kp[3 * k], y[k] = kp[3 * k + 1], z[k] = kp[3 * k + 2];
      bound = sigma2 * 1.00001f;
    }
#endif
  }
};

// Calls fn(k, w, r, d) for every kernel point k with influence w > 0 on the neighbour offset dx,
// in increasing k, with w, r and d from influence(): the same calls, bit for bit, as the scalar
// loop over k. In float with AVX-512, squared distances to 16 kernel points at a time pick the
// candidates (on the benchmark shapes ~1 of 15 has w > 0) and influence() decides on them
// alone. The two squared distances are rounded sums of the same three squares, so they differ by
// a few ulp (relative 4u = 2.4e-7); a kernel point that passes d2 < sigma^2 in influence()
// always passes d2 < sigma^2 (1 + 1e-5) here. NaN offsets pass neither test.
template <typename T, typename Fn>
inline void for_each_influence(const KernelScan<T>& ks, const T* dx, Fn&& fn) {
#if defined(__AVX512F__)
  if constexpr (std::is_same_v<T, float>) {
    const __m512 px = _mm512_set1_ps(dx[0]), py = _mm512_set1_ps(dx[1]), pz = _mm512_set1_ps(dx[2]);
    const __m512 bound = _mm512_set1_ps(ks.bound);
    for (int64_t b = 0; b < ks.K; b += 16) {
      const __m512 rx = _mm512_sub_ps(px, _mm512_loadu_ps(ks.x.data() + b));
      const __m512 ry = _mm512_sub_ps(py, _mm512_loadu_ps(ks.y.data() + b));
      const __m512 rz = _mm512_sub_ps(pz, _mm512_loadu_ps(ks.z.data() + b));
      const __m512 d2 = _mm512_fmadd_ps(rz, rz, _mm512_fmadd_ps(ry, ry, _mm512_mul_ps(rx, rx)));
      for (unsigned m = _mm512_cmp_ps_mask(d2, bound, _CMP_LT_OQ); m; m &= m - 1) {
        const int64_t k = b + __builtin_ctz(m);
        T r[3], d;
        const T w = influence(dx, ks.kp + k * 3, ks.inv_sigma, ks.sigma2, r, &d);
        if (w > T(0)) fn(k, w, r, d);
      }
    }
    return;
  }
#endif
  for (int64_t k = 0; k < ks.K; ++k) {
    T r[3], d;
    const T w = influence(dx, ks.kp + k * 3, ks.inv_sigma, ks.sigma2, r, &d);
    if (w > T(0)) fn(k, w, r, d);
  }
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

// Rows per block: the per-thread scratch of one block, (B, K*C) values, stays ~256 KB (L2);
// depends only on the shapes, so the blocking (and every sum) is the same for any thread count.
// Every product is a single-threaded Eigen GEMM on one block (Eigen's own threaded GEMM is not
// bit-identical across thread counts). The blocks always run inside an OpenMP region, even a
// single block, because Eigen parallelises a product itself when called outside one.
inline int64_t block_rows(int64_t width) {
  return std::clamp<int64_t>(65536 / std::max<int64_t>(width, 1), 16, 256);
}

// Runs fn(scratch, r0, nr) over the fixed blocks [r0, r0 + nr) of B rows of [0, n), OpenMP over
// blocks, with one scratch buffer of B * width values per thread (allocated once per call).
template <typename T, typename Fn>
void for_each_block(int64_t n, int64_t B, int64_t width, const Fn& fn) {
  const int64_t blocks = (n + B - 1) / B;
#pragma omp parallel
  {
    std::vector<T> scratch(B * width);
#pragma omp for schedule(dynamic, 1)
    for (int64_t b = 0; b < blocks; ++b) fn(scratch.data(), b * B, std::min(B, n - b * B));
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

// Rows [q0, q1) of wf = sum_j w_qjk f_j into wf (q1 - q0, K*Cin); shadow entries are skipped.
template <typename T>
void weighted_features_rows(T* wf, const KpconvGeometry<T>& g, const KernelScan<T>& ks, const T* feats,
                            int64_t Cin, int64_t q0, int64_t q1) {
  const int64_t H = g.H, KC = g.K * Cin;
  std::fill(wf, wf + (q1 - q0) * KC, T(0));
  for (int64_t q = q0; q < q1; ++q) {
    T* wfq = wf + (q - q0) * KC;
    const T* pq = g.queries + q * 3;
    for (int64_t h = 0; h < H; ++h) {
      const int64_t j = g.neighbors[q * H + h];
      if (j >= g.M) continue;  // shadow: zero feature
      const T* sj = g.supports + j * 3;
      const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
      const T* fj = feats + j * Cin;
      for_each_influence(ks, dx, [&](int64_t k, T w, const T*, T) { axpy(wfq + k * Cin, w, fj, Cin); });
    }
  }
}

// Rows [j0, j1) of the transposed convolution a_jk = sum_{(q, h) : nb(q, h) = j} w_qjk ds_q
// into a (j1 - j0, K*Cout), summed over each support's incidences in (q, h) order.
template <typename T>
void transposed_rows(T* a, const KpconvGeometry<T>& g, const KernelScan<T>& ks, const KpconvIncidence& inc,
                     const T* ds, int64_t Cout, int64_t j0, int64_t j1) {
  const int64_t KO = g.K * Cout;
  std::fill(a, a + (j1 - j0) * KO, T(0));
  for (int64_t j = j0; j < j1; ++j) {
    T* aj = a + (j - j0) * KO;
    const T* sj = g.supports + j * 3;
    for (int64_t s = inc.offsets[j]; s < inc.offsets[j + 1]; ++s) {
      const int64_t q = inc.slots[s] / g.H;
      const T* pq = g.queries + q * 3;
      const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
      for_each_influence(ks, dx, [&](int64_t k, T w, const T*, T) { axpy(aj + k * Cout, w, ds + q * Cout, Cout); });
    }
  }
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
void kpconv_forward(T* out, T* scale, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                    int64_t Cin, int64_t Cout) {
  const int64_t KC = g.K * Cin;
  Eigen::Map<const RowMat<T>> W(weights, KC, Cout);
  const KernelScan<T> ks(g);
  for_each_block<T>(g.N, block_rows(KC), KC, [&](T* wf, int64_t q0, int64_t nr) {
    weighted_features_rows(wf, g, ks, feats, Cin, q0, q0 + nr);
    Eigen::Map<RowMat<T>> O(out + q0 * Cout, nr, Cout);
    O.noalias() = Eigen::Map<const RowMat<T>>(wf, nr, KC) * W;
    for (int64_t q = q0; q < q0 + nr; ++q) {
      scale[q] = neighbour_scale(g, q, feats, Cin);
      O.row(q - q0) *= scale[q];
    }
  });
}

template <typename T>
void kpconv_backward(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout,
                     const T* scale, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                     int64_t Cin, int64_t Cout, const KpconvIncidence* incidence) {
  const int64_t N = g.N, M = g.M, K = g.K, H = g.H, KC = K * Cin, KO = K * Cout;
  if (N == 0) return;
  // ds = scale . dout: (N, Cout), the gradient of the unnormalised product wf @ W.
  RowMat<T> ds = Eigen::Map<const RowMat<T>>(dout, N, Cout);
  ds.array().colwise() *= Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>(scale, N);
  const KernelScan<T> ks(g);  // the kernel points, laid out once for every block below
  const T inv_sigma = ks.inv_sigma;

  if (dweights) {
    // dW = wf^T ds, wf recomputed block by block (never stored). The N rows are split into a
    // fixed number of chunks (a function of N only); each chunk sums its blocks in order into its
    // own partial, and the partials are added in chunk order: deterministic for any thread count.
    const int64_t B = block_rows(KC), blocks = (N + B - 1) / B;
    const int64_t chunks = std::clamp<int64_t>(N / 512, 1, 8);
    std::vector<T> partial(chunks * KC * Cout, T(0));
#pragma omp parallel
    {
      std::vector<T> wf(B * KC);
#pragma omp for schedule(dynamic, 1)
      for (int64_t c = 0; c < chunks; ++c) {
        Eigen::Map<RowMat<T>> P(partial.data() + c * KC * Cout, KC, Cout);
        for (int64_t b = c * blocks / chunks; b < (c + 1) * blocks / chunks; ++b) {
          const int64_t q0 = b * B, nr = std::min(B, N - q0);
          weighted_features_rows(wf.data(), g, ks, feats, Cin, q0, q0 + nr);
          P.noalias() += Eigen::Map<const RowMat<T>>(wf.data(), nr, KC).transpose() *
                         ds.middleRows(q0, nr);
        }
      }
    }
    Eigen::Map<RowMat<T>> dW(dweights, KC, Cout);
    for (int64_t c = 0; c < chunks; ++c)
      dW += Eigen::Map<const RowMat<T>>(partial.data() + c * KC * Cout, KC, Cout);
  }
  if (!dfeats && !dqueries && !dsupports) return;

  KpconvIncidence own;
  if (!incidence && (dfeats || dsupports)) {
    own = kpconv_incidence(g);
    incidence = &own;
  }
  // W with its axes permuted: Wt (K*Cout, Cin) for dfeats, Wr (Cin, K*Cout) for the positions.
  RowMat<T> Wt(KO, Cin), Wr(Cin, KO);
  for (int64_t k = 0; k < K; ++k)
    for (int64_t c = 0; c < Cin; ++c)
      for (int64_t o = 0; o < Cout; ++o) {
        const T w = weights[(k * Cin + c) * Cout + o];
        Wt(k * Cout + o, c) = w;
        Wr(c, k * Cout + o) = w;
      }

  if (dfeats) {
    // Transposed convolution per block of supports, then dfeats_block += a_block @ Wt.
    for_each_block<T>(M, block_rows(KO), KO, [&](T* a, int64_t j0, int64_t nr) {
      transposed_rows(a, g, ks, *incidence, ds.data(), Cout, j0, j0 + nr);
      Eigen::Map<RowMat<T>>(dfeats + j0 * Cin, nr, Cin).noalias() +=
          Eigen::Map<const RowMat<T>>(a, nr, KO) * Wt;
    });
  }

  // Positions: dL/dw_qjk = f_j . W_k ds_q; w = 1 - d/sigma with r = s_j - q - x_k, d = |r|, so
  // dL/d(s_j - q) = -dL/dw r / (sigma d) (zero at d = 0, kinks at d = sigma ignored).
  if (dsupports) {
    // Per block of supports: p_j = f_j @ Wr (K*Cout per support), then dot with ds_q.
    for_each_block<T>(M, block_rows(KO), KO, [&](T* pbuf, int64_t j0, int64_t nr) {
      Eigen::Map<RowMat<T>>(pbuf, nr, KO).noalias() =
          Eigen::Map<const RowMat<T>>(feats + j0 * Cin, nr, Cin) * Wr;
      for (int64_t j = j0; j < j0 + nr; ++j) {
        const T* sj = g.supports + j * 3;
        const T* pj = pbuf + (j - j0) * KO;
        T dsj[3] = {0, 0, 0};
        for (int64_t s = incidence->offsets[j]; s < incidence->offsets[j + 1]; ++s) {
          const int64_t q = incidence->slots[s] / H;
          const T* pq = g.queries + q * 3;
          const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
          for_each_influence(ks, dx, [&](int64_t k, T, const T* r, T d) {
            if (!(d > T(0))) return;
            const T coef = -dot(pj + k * Cout, ds.data() + q * Cout, Cout) * inv_sigma / d;
            dsj[0] += coef * r[0], dsj[1] += coef * r[1], dsj[2] += coef * r[2];
          });
        }
        for (int c = 0; c < 3; ++c) dsupports[j * 3 + c] += dsj[c];
      }
    });
  }
  if (dqueries) {
    // Per block of queries: dwf_q = W ds_q (K*Cin per query), then dot with the neighbours' f_j.
    Eigen::Map<const RowMat<T>> W(weights, KC, Cout);
    for_each_block<T>(N, block_rows(KC), KC, [&](T* dwf, int64_t q0, int64_t nr) {
      Eigen::Map<RowMat<T>>(dwf, nr, KC).noalias() = ds.middleRows(q0, nr) * W.transpose();
      for (int64_t q = q0; q < q0 + nr; ++q) {
        const T* pq = g.queries + q * 3;
        const T* dwfq = dwf + (q - q0) * KC;
        T dq[3] = {0, 0, 0};
        for (int64_t h = 0; h < H; ++h) {
          const int64_t j = g.neighbors[q * H + h];
          if (j >= M) continue;
          const T* sj = g.supports + j * 3;
          const T dx[3] = {sj[0] - pq[0], sj[1] - pq[1], sj[2] - pq[2]};
          for_each_influence(ks, dx, [&](int64_t k, T, const T* r, T d) {
            if (!(d > T(0))) return;
            const T coef = dot(dwfq + k * Cin, feats + j * Cin, Cin) * inv_sigma / d;  // dx/dq = -1
            dq[0] += coef * r[0], dq[1] += coef * r[1], dq[2] += coef * r[2];
          });
        }
        for (int c = 0; c < 3; ++c) dqueries[q * 3 + c] += dq[c];
      }
    });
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
  template void kpconv_forward<T>(T*, T*, const KpconvGeometry<T>&, const T*, const T*, int64_t,  \
                                  int64_t);                                                       \
  template void kpconv_backward<T>(T*, T*, T*, T*, const T*, const T*, const KpconvGeometry<T>&,  \
                                   const T*, const T*, int64_t, int64_t, const KpconvIncidence*); \
  template void kpconv_forward_naive<T>(T*, const KpconvGeometry<T>&, const T*, const T*, int64_t, \
                                        int64_t);                                                 \
  template void kpconv_backward_naive<T>(T*, T*, T*, T*, const T*, const KpconvGeometry<T>&,      \
                                         const T*, const T*, int64_t, int64_t);
COTREG_KPCONV_INSTANTIATE(float)
COTREG_KPCONV_INSTANTIATE(double)
#undef COTREG_KPCONV_INSTANTIATE

}  // namespace cotreg
