#include "ot/gemm.h"

#include "common/check.h"

#ifdef COTREG_HAVE_OPENBLAS
#include <cblas.h>
#endif

#include <algorithm>
#include <cmath>
#include <atomic>
#include <vector>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace cotreg::ot {

namespace {
// The default: our double kernel where the build has AVX-512, else Eigen. Eigen was measured
// faster than OpenBLAS single-threaded on this machine (AVX-512: 55-57 vs 46 GFLOP/s at
// N = 512-1024, docs/benchmarks.md), and its OpenMP threads do not leave a spinning OpenBLAS
// pthread pool behind that competes with the solver's OpenMP LSE loops on 2 cores; the kernel
// below runs at about 1.4x Eigen's rate (docs/benchmarks.md, ot/, "Session 20").
std::atomic<GemmBackend> g_backend{gemm_have_kernel() ? GemmBackend::Kernel : GemmBackend::Eigen};

// Products below this many multiply-adds use Eigen whatever the backend: packing does not pay
// there, and the small problems of the parity fixtures keep Eigen's bits.
constexpr double kKernelMinWork = double(1 << 21);

#ifdef __AVX512F__
// C (m x n, column stride ldc) += alpha op(A) op(B) on one thread, as BLIS does it: op(B) is
// packed kKc rows at a time into slivers of kNr columns, op(A) kMc x kKc at a time into slivers of
// kMr rows, and a kMr x kNr register tile (24 accumulators: 3 x 8 doubles by 8 columns) runs over
// each pair of slivers with one broadcast of B and three FMAs per column and k. The block sizes
// keep a B sliver (16 KB) in L1 and the packed A block (288 KB) in L2 (Zen 5 here: 48 KB / 1 MB);
// of KC = 192-320 and MC = 72-144, 256 / 144 was among the fastest (about 90 GFLOP/s at N = 512-
// 2048 against Eigen's 60; a scratch sweep, the kept setting measured by BM_Gemm_Kernel).
// op(A)(i, p) = a[i ais + p aps], op(B)(p, j) = b[p bps + j bjs]. The summation order over k is
// fixed (kKc blocks, then p in order), so the result depends on the sizes only.
namespace kernel {
constexpr long kMr = 24, kNr = 8, kKc = 256, kMc = 144;

// Packs a len x kc panel, x(i, p) = x[i si + p sp], into slivers of W consecutive i: sliver
// i0 / W is (kc, W) row-major at out + i0 kc; a short last sliver is padded with zeros (its
// lanes are computed but never stored back). op(A) with W = kMr (i = rows), op(B) with W = kNr
// (i = columns).
template <long W>
void pack(long len, long kc, const double* x, long si, long sp, double* out) {
  for (long i0 = 0; i0 < len; i0 += W) {
    const long h = std::min(W, len - i0);
    double* o = out + i0 * kc;
    for (long p = 0; p < kc; ++p, o += W) {
      long i = 0;
      for (; i < h; ++i) o[i] = x[(i0 + i) * si + p * sp];
      for (; i < W; ++i) o[i] = 0;
    }
  }
}

// C tile (h <= kMr rows, w <= kNr columns) += alpha A_sliver B_sliver. micro and gemm_block are
// kept out of line so that the register allocation of the tile does not depend on what the
// caller inlines around it (inlined into gemm's block lambda the kernel ran at 0.80-0.86x its
// rate, `scripts/ab_ot_bench.sh OLD NEW 'BM_Gemm_Kernel/(512|1024)/1/' 3 GFLOPs`).
__attribute__((noinline)) void micro(long kc, const double* A, const double* B, double* C, long ldc, double alpha, long h, long w) {
  __m512d c[kNr][3];
  for (long j = 0; j < kNr; ++j) c[j][0] = c[j][1] = c[j][2] = _mm512_setzero_pd();
  for (long p = 0; p < kc; ++p, A += kMr, B += kNr) {
    const __m512d a0 = _mm512_loadu_pd(A), a1 = _mm512_loadu_pd(A + 8), a2 = _mm512_loadu_pd(A + 16);
#pragma GCC unroll 8
    for (long j = 0; j < kNr; ++j) {
      const __m512d bj = _mm512_set1_pd(B[j]);
      c[j][0] = _mm512_fmadd_pd(a0, bj, c[j][0]);
      c[j][1] = _mm512_fmadd_pd(a1, bj, c[j][1]);
      c[j][2] = _mm512_fmadd_pd(a2, bj, c[j][2]);
    }
  }
  const __m512d al = _mm512_set1_pd(alpha);
  if (h == kMr && w == kNr) {
    for (long j = 0; j < kNr; ++j)
      for (long q = 0; q < 3; ++q) {
        double* cp = C + j * ldc + 8 * q;
        _mm512_storeu_pd(cp, _mm512_fmadd_pd(al, c[j][q], _mm512_loadu_pd(cp)));
      }
    return;
  }
  alignas(64) double t[kNr][kMr];
  for (long j = 0; j < kNr; ++j)
    for (long q = 0; q < 3; ++q) _mm512_store_pd(&t[j][8 * q], c[j][q]);
  for (long j = 0; j < w; ++j)
    for (long i = 0; i < h; ++i) C[j * ldc + i] = std::fma(alpha, t[j][i], C[j * ldc + i]);  // as the full tile
}

__attribute__((noinline)) void gemm_block(long m, long n, long k, double alpha, const double* a, long ais, long aps, const double* b, long bps,
                long bjs, double* C, long ldc) {
  std::vector<double> Ap(size_t(kMc * kKc)), Bp(size_t(kKc * ((n + kNr - 1) / kNr * kNr)));
  for (long p0 = 0; p0 < k; p0 += kKc) {
    const long kc = std::min(kKc, k - p0);
    pack<kNr>(n, kc, b + p0 * bps, bjs, bps, Bp.data());
    for (long i0 = 0; i0 < m; i0 += kMc) {
      const long mc = std::min(kMc, m - i0);
      pack<kMr>(mc, kc, a + i0 * ais + p0 * aps, ais, aps, Ap.data());
      for (long j0 = 0; j0 < n; j0 += kNr)
        for (long ii = 0; ii < mc; ii += kMr)
          micro(kc, Ap.data() + ii * kc, Bp.data() + j0 * kc, C + j0 * ldc + i0 + ii, ldc, alpha,
                std::min(kMr, mc - ii), std::min(kNr, n - j0));
    }
  }
}
}  // namespace kernel
#endif
}  // namespace

bool gemm_have_kernel() {
#ifdef __AVX512F__
  return true;
#else
  return false;
#endif
}

bool gemm_have_openblas() {
#ifdef COTREG_HAVE_OPENBLAS
  return true;
#else
  return false;
#endif
}

void gemm_set_backend(GemmBackend b) {
  COTREG_CHECK(b != GemmBackend::OpenBlas || gemm_have_openblas(),
               "gemm_set_backend: built without OpenBLAS (cotreg_blas)");
  COTREG_CHECK(b != GemmBackend::Kernel || gemm_have_kernel(), "gemm_set_backend: the kernel needs AVX-512");
  g_backend = b;
}

GemmBackend gemm_backend() { return g_backend; }

void gemm_set_threads(int n) {
  COTREG_CHECK(n >= 1, "gemm_set_threads: need n >= 1, got " << n);
#ifdef COTREG_HAVE_OPENBLAS
  openblas_set_num_threads(n);
#endif
}

template <typename T>
void gemm(bool ta, bool tb, T alpha, const Mat<T>& A, const Mat<T>& B, T beta, Mat<T>& C) {
  const long m = ta ? A.cols() : A.rows(), k = ta ? A.rows() : A.cols();
  const long kb = tb ? B.cols() : B.rows(), n = tb ? B.rows() : B.cols();
  COTREG_CHECK(k == kb, "gemm: inner dimensions differ (" << k << " vs " << kb << ")");
  if (beta == T(0)) {
    C.resize(m, n);
  } else {
    COTREG_CHECK(C.rows() == m && C.cols() == n, "gemm: C is " << C.rows() << "x" << C.cols()
                                                               << ", expected " << m << "x" << n);
  }
  if (m == 0 || n == 0) return;
  if (k == 0) {
    if (beta == T(0)) C.setZero(); else C *= beta;
    return;
  }
#ifdef COTREG_HAVE_OPENBLAS
  if (g_backend == GemmBackend::OpenBlas) {
    const auto TA = ta ? CblasTrans : CblasNoTrans, TB = tb ? CblasTrans : CblasNoTrans;
    if constexpr (std::is_same_v<T, double>)
      cblas_dgemm(CblasColMajor, TA, TB, m, n, k, alpha, A.data(), A.rows(), B.data(), B.rows(), beta,
                  C.data(), C.rows());
    else
      cblas_sgemm(CblasColMajor, TA, TB, m, n, k, alpha, A.data(), A.rows(), B.data(), B.rows(), beta,
                  C.data(), C.rows());
    return;
  }
#endif
  if (beta == T(0)) C.setZero(); else if (beta != T(1)) C *= beta;
  // Deterministic threading: C is cut into fixed column blocks (128 columns, or n / 2 rounded
  // down to a multiple of 128 when wider: each block repacks op(A), so fewer blocks are faster,
  // 3 % at n = 1024 against n / 4, and two blocks still split evenly over 2 threads), each
  // computed by one single-threaded GEMM, the kernel's or Eigen's (Eigen does not thread inside
  // an OpenMP region), the blocks spread over the threads. The blocking never depends on the thread count, so results
  // are bit-identical for 1 and 2 threads (Eigen's own threaded GEMM picks its blocking from the
  // thread count and is not). Products below 2^24 multiply-adds run as one block.
  const long blk = std::max(128L, (n / 2) / 128 * 128);  // a function of n only (1024: 512, 2048: 1024)
  const bool one = double(m) * double(n) * double(k) < double(1 << 24) || n < 2 * blk;
  const long nblk = one ? 1 : (n + blk - 1) / blk;
#ifdef __AVX512F__
  // The kernel (double, large enough) or Eigen, on the same column blocks.
  const bool use_kernel = std::is_same_v<T, double> && g_backend == GemmBackend::Kernel &&
                          double(m) * double(n) * double(k) >= kKernelMinWork;
#endif
  auto block = [&](long b) {
    const long j0 = one ? 0 : b * blk, w = one ? n : std::min(blk, n - j0);
#ifdef __AVX512F__
    if constexpr (std::is_same_v<T, double>) {
      if (use_kernel) {  // op(A)(i, p) and op(B)(p, j) as strides into the column-major storage
        const long lda = A.rows(), ldb = B.rows();
        const long ais = ta ? lda : 1, aps = ta ? 1 : lda, bps = tb ? ldb : 1, bjs = tb ? 1 : ldb;
        kernel::gemm_block(m, w, k, alpha, A.data(), ais, aps, B.data() + j0 * bjs, bps, bjs, C.data() + j0 * m, m);
        return;
      }
    }
#endif
    auto Cb = C.middleCols(j0, w);
    if (!ta && !tb) Cb.noalias() += alpha * A * B.middleCols(j0, w);
    else if (ta && !tb) Cb.noalias() += alpha * A.transpose() * B.middleCols(j0, w);
    else if (!ta && tb) Cb.noalias() += alpha * A * B.middleRows(j0, w).transpose();
    else Cb.noalias() += alpha * A.transpose() * B.middleRows(j0, w).transpose();
  };
  if (one) {
    // Serial Eigen for this block, then the caller's setting back. Eigen's thread count is
    // process-global, and autograd/gemm.cc keeps it at 1 for the whole process; resetting it to
    // "follow OpenMP" here used to switch Eigen's own GEMM threading on for every later product,
    // so training after a validation (which runs the OT) depended on the thread count.
    const int prev = Eigen::nbThreads();
    Eigen::setNbThreads(1);
    block(0);
    Eigen::setNbThreads(prev);
    return;
  }
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(static)
#endif
  for (long b = 0; b < nblk; ++b) block(b);
}

template void gemm<float>(bool, bool, float, const Mat<float>&, const Mat<float>&, float, Mat<float>&);
template void gemm<double>(bool, bool, double, const Mat<double>&, const Mat<double>&, double, Mat<double>&);

}  // namespace cotreg::ot
