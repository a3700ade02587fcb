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

// exp(x) with 0 below lo: Eigen's vectorised exp (pexp) with the entries below lo masked to 0.
// Eigen 3.4 evaluates select() one coefficient at a time, through std::exp, which made the
// old `(x < lo).select(0, x.exp())` 5x slower than pexp (`build/ot_bench --benchmark_filter=BM_ExpFlush`:
// 97 us against 480 us for exp_flush_libm on 65 536 doubles; docs/benchmarks.md, ot/, "Session 19"). The scalar call runs the packet formula on a packet of one, so an entry gets the same
// value whichever of Eigen's loops (packet body, scalar head or tail) reaches it.
template <typename T>
struct ExpFlushOp {
  using Packet = typename Eigen::internal::packet_traits<T>::type;
  static constexpr T lo() { return std::is_same_v<T, float> ? T(-87.3) : T(-708.3); }
  EIGEN_STRONG_INLINE T operator()(const T& x) const {
    return Eigen::internal::pfirst(packetOp(Eigen::internal::pset1<Packet>(x)));
  }
  EIGEN_STRONG_INLINE Packet packetOp(const Packet& x) const {
    using namespace Eigen::internal;
    return pandnot(pexp(x), pcmp_lt(x, pset1<Packet>(lo())));  // exp(x) & ~(x < lo); NaN stays NaN
  }
};

// exp(x) with 0 below the normal range (x < -708.3 in double, -87.3 in float, and -inf). Eigen's
// vectorised exp saturates there at the smallest normal (~2e-308) instead of underflowing;
// plans must have exact zeros on empty rows. Subnormal results are flushed to 0.
template <typename Derived>
auto exp_flush(const Eigen::MatrixBase<Derived>& x) {
  using T = typename Derived::Scalar;
  return x.array().unaryExpr(ExpFlushOp<T>()).matrix();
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
}  // namespace Eigen::internal
