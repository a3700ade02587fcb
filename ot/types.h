// Shared Eigen aliases and small helpers of the ot/ module.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#ifdef __linux__
#include <sys/mman.h>
#endif
#ifdef EIGEN_VECTORIZE_AVX512
#include <immintrin.h>
#endif

namespace cotreg::ot {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;  // column-major
template <typename T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <typename T>
using MatRef = Eigen::Ref<const Mat<T>>;
template <typename T>
using VecRef = Eigen::Ref<const Vec<T>>;

template <typename T>
constexpr T neg_inf() {
  return -std::numeric_limits<T>::infinity();
}

// Floor for the shifted log-sum-exp arguments x - max (see lse.h): the reference raises them to
// -700 in double. Any floored term is below 1e-304 next to the row's exp(0) = 1, so sums are
// unchanged, but exp stays off its slow underflow path. float: exp(-87) is the smallest normal.
template <typename T>
constexpr T lse_floor() {
  return std::is_same_v<T, float> ? T(-87) : T(-700);
}

#ifdef EIGEN_VECTORIZE_AVX512
// exp of 8 doubles without a division (Eigen 3.4's pexp divides two polynomials and builds 2^k
// from integers through a permute): exp(x) = 2^k e^r with k = round(x / ln 2) and
// r = x - k ln 2 in two parts (Cody-Waite), |r| <= ln 2 / 2; e^r by its Taylor series to r^13
// (the tail is below 5e-18 relative); 2^k by scalef, which overflows to inf and underflows
// through the subnormals to 0. x is clamped to [-746, 710] first (e^x is 0 or inf beyond), NaN
// passes through the clamp. Within 1 ulp of glibc's exp (tests/ot/types_test.cc). As exp_flush,
// 65 536 doubles take 31 us against 97 us with Eigen's pexp (`build/ot_bench --benchmark_filter=BM_ExpFlush`
// here and on a build of fe313bb; docs/benchmarks.md, ot/, "Session 20").
inline __m512d exp_avx512(__m512d x) {
  x = _mm512_min_pd(_mm512_set1_pd(710.0), _mm512_max_pd(_mm512_set1_pd(-746.0), x));  // NaN: the 2nd operand
  const __m512d k = _mm512_roundscale_pd(_mm512_mul_pd(x, _mm512_set1_pd(1.4426950408889634)),
                                         _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512d r = _mm512_fnmadd_pd(k, _mm512_set1_pd(6.93147180369123816490e-01), x);  // ln 2, high part
  r = _mm512_fnmadd_pd(k, _mm512_set1_pd(1.90821492927058770002e-10), r);           // and the rest
  // e^r = 1 + r (1 + r Q(r)), Q = sum_{i=0..11} r^i / (i + 2)! by Estrin's scheme: 5 levels of
  // FMAs instead of Horner's 13 (the sweep is latency-bound), the last two as Horner's for the
  // rounding (Estrin all the way rounds 1 + r first: 2 ulp).
  const auto c = [](double v) { return _mm512_set1_pd(v); };
  const __m512d r2 = _mm512_mul_pd(r, r), r4 = _mm512_mul_pd(r2, r2), r8 = _mm512_mul_pd(r4, r4);
  const __m512d q0 = _mm512_fmadd_pd(r, c(1.0 / 6), c(0.5)), q1 = _mm512_fmadd_pd(r, c(1.0 / 120), c(1.0 / 24)),
                q2 = _mm512_fmadd_pd(r, c(1.0 / 5040), c(1.0 / 720)),
                q3 = _mm512_fmadd_pd(r, c(1.0 / 362880), c(1.0 / 40320)),
                q4 = _mm512_fmadd_pd(r, c(1.0 / 39916800), c(1.0 / 3628800)),
                q5 = _mm512_fmadd_pd(r, c(1.0 / 6227020800), c(1.0 / 479001600));  // 1/(2j+2)! + r/(2j+3)!
  const __m512d s0 = _mm512_fmadd_pd(r2, q1, q0), s1 = _mm512_fmadd_pd(r2, q3, q2), s2 = _mm512_fmadd_pd(r2, q5, q4);
  const __m512d Q = _mm512_fmadd_pd(r8, s2, _mm512_fmadd_pd(r4, s1, s0));
  const __m512d p = _mm512_fmadd_pd(r, _mm512_fmadd_pd(r, Q, c(1.0)), c(1.0));
  return _mm512_scalef_pd(p, k);
}

// log of 8 doubles, fdlibm's reduction with one division and no integer work: x = m 2^e with
// m in [0.75, 1.5) (getmant / getexp, exact, subnormals included), f = m - 1, s = f / (2 + f),
// log(1 + f) = 2 atanh(s) = f - s f + s R, R = 2 s^2 / 3 + 2 s^4 / 5 + ... (to s^22; |s| < 0.2, the
// tail is below 1e-18; Estrin's scheme), summed as fdlibm does: log x = e ln2_hi - ((f^2/2 - (s (f^2/2 + R) + e ln2_lo)) - f).
// 0 -> -inf (getexp), inf -> inf, x < 0 and NaN -> NaN (getmant's NaN sign mode). Within 1 ulp of
// glibc's log (tests/ot/types_test.cc); 2x the speed of Eigen's plog here (65 536 doubles: 41 us
// against 81 us, `build/ot_bench --benchmark_filter='BM_Log(Fast|Eigen)'`).
inline __m512d log_avx512(__m512d x) {
  __m512d m = _mm512_getmant_pd(x, _MM_MANT_NORM_1_2, _MM_MANT_SIGN_nan);  // [1, 2)
  __m512d e = _mm512_getexp_pd(x);                                           // floor(log2 x)
  const __mmask8 hi = _mm512_cmp_pd_mask(m, _mm512_set1_pd(1.5), _CMP_GE_OQ);
  m = _mm512_mask_mul_pd(m, hi, m, _mm512_set1_pd(0.5));  // [0.75, 1.5)
  e = _mm512_mask_add_pd(e, hi, e, _mm512_set1_pd(1.0));
  const __m512d f = _mm512_sub_pd(m, _mm512_set1_pd(1.0));  // exact
  const __m512d s = _mm512_div_pd(f, _mm512_add_pd(f, _mm512_set1_pd(2.0)));
  const __m512d z = _mm512_mul_pd(s, s);
  // R = z p(z), p = sum_{k=1..11} 2 z^(k-1) / (2k+1), by Estrin's scheme (latency, as in exp_avx512).
  const auto c = [](int k) { return _mm512_set1_pd(2.0 / (2 * k + 1)); };
  const __m512d z2 = _mm512_mul_pd(z, z), z4 = _mm512_mul_pd(z2, z2), z8 = _mm512_mul_pd(z4, z4);
  const __m512d q0 = _mm512_fmadd_pd(z, c(2), c(1)), q1 = _mm512_fmadd_pd(z, c(4), c(3)),
                q2 = _mm512_fmadd_pd(z, c(6), c(5)), q3 = _mm512_fmadd_pd(z, c(8), c(7)),
                q4 = _mm512_fmadd_pd(z, c(10), c(9));
  const __m512d s0 = _mm512_fmadd_pd(z2, q1, q0), s1 = _mm512_fmadd_pd(z2, q3, q2), s2 = _mm512_fmadd_pd(z2, c(11), q4);
  const __m512d R = _mm512_mul_pd(z, _mm512_fmadd_pd(z8, s2, _mm512_fmadd_pd(z4, s1, s0)));
  const __m512d hfsq = _mm512_mul_pd(_mm512_set1_pd(0.5), _mm512_mul_pd(f, f));
  const __m512d inner = _mm512_fmadd_pd(s, _mm512_add_pd(hfsq, R), _mm512_mul_pd(e, _mm512_set1_pd(1.90821492927058770002e-10)));
  return _mm512_fmsub_pd(e, _mm512_set1_pd(6.93147180369123816490e-01), _mm512_sub_pd(_mm512_sub_pd(hfsq, inner), f));
}
#endif

// log of a packet: log_avx512 for 8 doubles where the build has AVX-512, else Eigen's plog.
template <typename Packet>
EIGEN_STRONG_INLINE Packet plog_fast(const Packet& x) {
  return Eigen::internal::plog(x);
}
#ifdef EIGEN_VECTORIZE_AVX512
EIGEN_STRONG_INLINE __m512d plog_fast(const __m512d& x) { return log_avx512(x); }
#endif

// log(x) entry by entry with plog_fast; the scalar call runs the packet formula (as ExpFlushOp).
template <typename T>
struct LogFastOp {
  using Packet = typename Eigen::internal::packet_traits<T>::type;
  EIGEN_STRONG_INLINE T operator()(const T& x) const {
    return Eigen::internal::pfirst(packetOp(Eigen::internal::pset1<Packet>(x)));
  }
  EIGEN_STRONG_INLINE Packet packetOp(const Packet& x) const { return plog_fast(x); }
};
template <typename Derived>
auto log_fast(const Eigen::ArrayBase<Derived>& x) {
  return x.unaryExpr(LogFastOp<typename Derived::Scalar>());
}

// exp of a packet: exp_avx512 for 8 doubles where the build has AVX-512, else Eigen's pexp.
template <typename Packet>
EIGEN_STRONG_INLINE Packet pexp_fast(const Packet& x) {
  return Eigen::internal::pexp(x);
}
#ifdef EIGEN_VECTORIZE_AVX512
EIGEN_STRONG_INLINE __m512d pexp_fast(const __m512d& x) { return exp_avx512(x); }
#endif

// exp(x) with 0 below lo: a vectorised exp (pexp_fast) with the entries below lo masked to 0.
// Eigen 3.4 evaluates select() one coefficient at a time, through std::exp, which made the
// old `(x < lo).select(0, x.exp())` 5x slower than pexp (`build/ot_bench --benchmark_filter=BM_ExpFlush`:
// 97 us with pexp, 31 us with exp_avx512, against 480 us for exp_flush_libm on 65 536 doubles;
// docs/benchmarks.md, ot/, "Session 19" and "Session 20"). The scalar call runs the packet formula
// on a packet of one, so an entry gets the same value whichever of Eigen's loops (packet body,
// scalar head or tail) reaches it.
template <typename T>
struct ExpFlushOp {
  using Packet = typename Eigen::internal::packet_traits<T>::type;
  static constexpr T lo() { return std::is_same_v<T, float> ? T(-87.3) : T(-708.3); }
  EIGEN_STRONG_INLINE T operator()(const T& x) const {
    return Eigen::internal::pfirst(packetOp(Eigen::internal::pset1<Packet>(x)));
  }
  EIGEN_STRONG_INLINE Packet packetOp(const Packet& x) const {
    using namespace Eigen::internal;
    return pandnot(pexp_fast(x), pcmp_lt(x, pset1<Packet>(lo())));  // exp(x) & ~(x < lo); NaN stays NaN
  }
};

// exp(x) with 0 below the normal range (x < -708.3 in double, -87.3 in float, and -inf). Eigen's
// vectorised exp saturates there at the smallest normal (~2e-308) instead of underflowing (and
// exp_avx512 goes through the subnormals);
// plans must have exact zeros on empty rows. Subnormal results are flushed to 0.
template <typename Derived>
auto exp_flush(const Eigen::MatrixBase<Derived>& x) {
  using T = typename Derived::Scalar;
  return x.array().unaryExpr(ExpFlushOp<T>()).matrix();
}
template <typename Derived>
auto exp_flush(const Eigen::ArrayBase<Derived>& x) {
  return x.unaryExpr(ExpFlushOp<typename Derived::Scalar>());
}

// The same with std::exp on every entry (one coefficient at a time): the coupled solver's plans
// G^k (ot/coupled.cc, new_plan) and their replay in the backward (ot/coupled_grad.cc) use it.
// G^k feeds H(G^k) / eps into the next outer step, which amplifies ulp differences of exp;
// with glibc's exp the plans stay within 1e-11 of the numpy reference's log Gamma (with exp_flush
// in new_plan instead, CoupledParity.PlanMatchesNumpyReference/2 fails at 1.4e-11). At eps = 0.001 those plans are sparse and
// new_plan takes exp only of the entries that do not underflow, so the scalar exp costs little.
template <typename Derived>
auto exp_flush_libm(const Eigen::MatrixBase<Derived>& x) {
  using T = typename Derived::Scalar;
  return x.array().unaryExpr([](T v) { return v < ExpFlushOp<T>::lo() ? T(0) : T(std::exp(v)); }).matrix();
}

// Asks the kernel for transparent huge pages on [p, p + bytes) (Linux, THP in madvise mode; a
// hint, failure is harmless). The solvers' (N, M) buffers are first touched once per call, and a
// page fault costs 5-10 us on this VM: 2048 of them per 8 MB buffer were a quarter of the first
// outer step at N = 1024 (docs/benchmarks.md, ot/); with 2 MB pages an 8 MB buffer takes a few.
inline void advise_huge_pages(void* p, size_t bytes) {
#ifdef __linux__
  constexpr uintptr_t kHuge = uintptr_t(2) << 20;
  if (bytes < 2 * kHuge) return;
  const uintptr_t b = (uintptr_t(p) + kHuge - 1) & ~(kHuge - 1), e = (uintptr_t(p) + bytes) & ~(kHuge - 1);
  if (e > b) madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

// x.resize(rows, cols), with huge pages asked for when it allocates (before the first touch).
template <typename T>
void resize_huge(Mat<T>& x, long rows, long cols) {
  if (x.rows() == rows && x.cols() == cols) return;
  x.resize(rows, cols);
  advise_huge_pages(x.data(), sizeof(T) * size_t(x.size()));
}

// out = x^T copied in 32 x 32 tiles: a plain transposed copy walks one side with the stride of a
// whole column (3x slower at 1024 x 1024 here, 6.2 vs 1.8 ms).
template <typename T>
void transpose_into(const Mat<T>& x, Mat<T>& out) {
  constexpr long b = 32;
  const long R = x.rows(), C = x.cols();
  resize_huge(out, C, R);
  for (long j0 = 0; j0 < C; j0 += b)
    for (long i0 = 0; i0 < R; i0 += b) {
      const long h = std::min(b, R - i0), w = std::min(b, C - j0);
      out.block(j0, i0, w, h) = x.block(i0, j0, h, w).transpose();
    }
}

// x == x^T exactly, compared tile by tile (as transpose_into).
template <typename T>
bool is_symmetric(const Mat<T>& x) {
  constexpr long b = 32;
  const long n = x.rows();
  if (x.cols() != n) return false;
  for (long j0 = 0; j0 < n; j0 += b)
    for (long i0 = j0; i0 < n; i0 += b) {
      const long h = std::min(b, n - i0), w = std::min(b, n - j0);
      if (x.block(i0, j0, h, w) != x.block(j0, i0, w, h).transpose()) return false;
    }
  return true;
}

template <typename T>
bool all_finite(const Eigen::MatrixBase<T>& x) {
  return x.allFinite();
}

}  // namespace cotreg::ot

namespace Eigen::internal {
template <typename T>
struct functor_traits<cotreg::ot::ExpFlushOp<T>> {  // vectorised wherever pexp is
  enum { Cost = 20 * NumTraits<T>::MulCost, PacketAccess = packet_traits<T>::HasExp };
};
template <typename T>
struct functor_traits<cotreg::ot::LogFastOp<T>> {  // vectorised wherever plog is
  enum { Cost = 20 * NumTraits<T>::MulCost, PacketAccess = packet_traits<T>::HasLog };
};
}  // namespace Eigen::internal
