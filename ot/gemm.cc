#include "ot/gemm.h"

#include "common/check.h"

#ifdef COTREG_HAVE_OPENBLAS
#include <cblas.h>
#endif

#include <algorithm>
#include <atomic>

namespace cotreg::ot {

namespace {
// Eigen by default: measured faster single-threaded on this machine (AVX-512: 55-57 vs 46
// GFLOP/s at N = 512-1024, docs/benchmarks.md), and its OpenMP threads do not leave a spinning
// OpenBLAS pthread pool behind that competes with the solver's OpenMP LSE loops on 2 cores.
std::atomic<GemmBackend> g_backend{GemmBackend::Eigen};
}  // namespace

bool gemm_have_openblas() {
#ifdef COTREG_HAVE_OPENBLAS
  return true;
#else
  return false;
#endif
}

void gemm_set_backend(GemmBackend b) {
  COTREG_CHECK(b == GemmBackend::Eigen || gemm_have_openblas(),
               "gemm_set_backend: built without OpenBLAS (cotreg_blas)");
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
  // computed by a single-threaded Eigen GEMM (Eigen does not thread inside an OpenMP region), the
  // blocks spread over the threads. The blocking never depends on the thread count, so results
  // are bit-identical for 1 and 2 threads (Eigen's own threaded GEMM picks its blocking from the
  // thread count and is not). Products below 2^24 multiply-adds run as one block.
  const long blk = std::max(128L, (n / 2) / 128 * 128);  // a function of n only (1024: 512, 2048: 1024)
  const bool one = double(m) * double(n) * double(k) < double(1 << 24) || n < 2 * blk;
  const long nblk = one ? 1 : (n + blk - 1) / blk;
  auto block = [&](long b) {
    const long j0 = one ? 0 : b * blk, w = one ? n : std::min(blk, n - j0);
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
