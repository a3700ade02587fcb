// Log-sum-exp kernels of the log-domain Sinkhorn half-steps (column-major N x M matrices).
//
//   lse_rows: out_i = LSE_j(K_ij + add_j)        (the u half-step, reduces over columns)
//   lse_cols: out_j = LSE_i(K_ij + add_i)        (the v half-step, reduces over rows)
//
// Each exp argument x - max is raised to lse_floor<T>() (-700 in double, as the reference
// pot_coupled_ot.py does; -87 in float). A floored term is below 1e-304 (1e-38) next to the
// exp(0) = 1 of the row maximum, so the sums are unchanged; it keeps exp off its underflow
// range, where glibc is slow and Eigen's vectorised pexp saturates at ~1e-308 instead of 0.
// A row (column) whose entries are all -inf gives -inf (an empty row), never NaN.
//
// Threading: lse_rows splits rows into one contiguous block per thread and walks the columns
// (contiguous loads); lse_cols splits columns. Every output entry is computed by the same
// sequence of operations whatever the thread count, so results are identical for 1 and 2 threads.
#pragma once

#include "ot/types.h"

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <algorithm>

namespace cotreg::ot {

// Work below this many entries runs on one thread (an OpenMP region costs a few microseconds).
constexpr long kLseParallelMin = 1L << 15;

// Whether work of this size should open an OpenMP region: at least min_work entries, more than
// one thread available, and not already inside a parallel region (a one-thread region, as a
// nested one is, still costs futex calls: the model's fine level solves its patch pairs inside
// one, about 10 regions per coupled solve, each entered thousands of times).
inline bool threaded(long work, long min_work = kLseParallelMin) {
#ifdef COTREG_HAVE_OPENMP
  return work >= min_work && omp_get_max_threads() > 1 && !omp_in_parallel();
#else
  (void)work;
  (void)min_work;
  return false;
#endif
}

// fn(k) for k in [0, n): OpenMP-parallel (static schedule) when threaded(work, min_work), else
// with no OpenMP region at all. Each k is computed alike either way.
template <typename Fn>
void for_each_index(long n, long work, Fn&& fn, long min_work = kLseParallelMin) {
  if (!threaded(work, min_work)) {
    for (long k = 0; k < n; ++k) fn(k);
    return;
  }
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(static)
#endif
  for (long k = 0; k < n; ++k) fn(k);
}

// Inside an OpenMP region: this thread's contiguous block [r0, r1) of N rows (all rows when
// not threaded). Blocks are multiples of 16 rows, so vector loops run on full packets.
inline void thread_row_block(long N, long& r0, long& r1) {
  r0 = 0;
  r1 = N;
#ifdef COTREG_HAVE_OPENMP
  const long nt = omp_get_num_threads(), tid = omp_get_thread_num();
  const long blk = ((N + nt - 1) / nt + 15) / 16 * 16;
  r0 = std::min(N, tid * blk);
  r1 = std::min(N, r0 + blk);
#endif
}

// fn(r0, r1) on each thread's row block of N rows (thread_row_block) when threaded(work), else
// fn(0, N) once with no OpenMP region (what a one-thread region would do).
template <typename Fn>
void for_each_row_block(long N, long work, Fn&& fn) {
  if (!threaded(work)) {
    fn(0L, N);
    return;
  }
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel
#endif
  {
    long r0, r1;
    thread_row_block(N, r0, r1);
    fn(r0, r1);
  }
}

// out: (N) = LSE_j(K_ij + add_j); K: (N, M); add: (M).
template <typename T>
void lse_rows(const Mat<T>& K, const Vec<T>& add, Vec<T>& out) {
  const long N = K.rows(), M = K.cols();
  out.resize(N);
  const T floor = lse_floor<T>();
  for_each_row_block(N, N * M, [&](long r0, long r1) {
    const long n = r1 - r0;
    if (n > 0) {
      auto mx = out.segment(r0, n).array();  // holds the row max, then the result
      mx.setConstant(neg_inf<T>());
      for (long j = 0; j < M; ++j) mx = mx.max(K.col(j).segment(r0, n).array() + add[j]);
      Eigen::Array<T, Eigen::Dynamic, 1> shift = (mx == neg_inf<T>()).select(T(0), mx);
      Eigen::Array<T, Eigen::Dynamic, 1> s = Eigen::Array<T, Eigen::Dynamic, 1>::Zero(n);
      for (long j = 0; j < M; ++j)
        s += ((K.col(j).segment(r0, n).array() + add[j] - shift).max(floor)).exp();
      mx = (mx == neg_inf<T>()).select(neg_inf<T>(), s.log() + shift);
    }
  });
}

// out: (M) = LSE_i(K_ij + add_i); K: (N, M); add: (N).
template <typename T>
void lse_cols(const Mat<T>& K, const Vec<T>& add, Vec<T>& out) {
  const long N = K.rows(), M = K.cols();
  out.resize(M);
  const T floor = lse_floor<T>();
  for_each_index(M, N * M, [&](long j) {
    const T mx = (K.col(j).array() + add.array()).maxCoeff();
    if (mx == neg_inf<T>()) {
      out[j] = neg_inf<T>();
      return;
    }
    out[j] = std::log(((K.col(j).array() + add.array() - mx).max(floor)).exp().sum()) + mx;
  });
}

// The paper's u (or v) update in log-scaling form (Theorem 3, Appendix C; derivation in
// docs/ot.md): log_u_i = rho (log mu_i - LSE_i), rho = tau / (tau + eps). A zero marginal
// entry (log mu_i = -inf) gives an empty row (-inf), never NaN.
template <typename T>
void half_step(const Vec<T>& log_m, const Vec<T>& lse, T rho, Vec<T>& out) {
  out = (log_m.array() == neg_inf<T>()).select(neg_inf<T>(), rho * (log_m - lse).array());
}

// max |a - b| over entries that are not -inf in both (empty rows do not count), NaN ignored.
template <typename T>
T max_change(const Vec<T>& a, const Vec<T>& b) {
  // Branch-free with a simd max reduction, so that it vectorises (it runs after every half-step;
  // GCC does not vectorise a plain floating max loop). A NaN difference is ignored, as
  // std::max(m, NaN) keeps m (maxpd with the operands in that order): -inf on both sides
  // (-inf - -inf), +inf on both, or a NaN entry. One -inf against a finite value gives inf.
  T m = 0;
  const T* pa = a.data();
  const T* pb = b.data();
#ifdef COTREG_HAVE_OPENMP
#pragma omp simd reduction(max : m)
#endif
  for (long i = 0; i < a.size(); ++i) m = std::max(m, std::abs(pa[i] - pb[i]));
  return m;
}

}  // namespace cotreg::ot
