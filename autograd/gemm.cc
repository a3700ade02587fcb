#include "autograd/gemm.h"

#include <Eigen/Core>

#include <algorithm>
#include <atomic>

#include "common/check.h"

#ifdef COTREG_HAVE_OPENBLAS
#include <cblas.h>
#endif
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

namespace cotreg::ag {

// gemm() parallelises over blocks itself; Eigen's own GEMM threading would make results depend
// on the thread count, so it is switched off once (Eigen::setNbThreads is process-global).
const bool g_eigen_serial = [] {
  Eigen::setNbThreads(1);
  return true;
}();

template <typename T>
void gemm_eigen(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
                const T* B, int64_t ldb, T beta, T* C, int64_t ldc) {
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<Mat, 0, Stride> c(C, M, N, Stride(ldc));
  if (beta == T(0)) c.setZero(); else if (beta != T(1)) c *= beta;
  if (K == 0) return;
  const int64_t ar = trans_a ? K : M, ac = trans_a ? M : K;
  const int64_t br = trans_b ? N : K, bc = trans_b ? K : N;
  Eigen::Map<const Mat, 0, Stride> a(A, ar, ac, Stride(lda));
  Eigen::Map<const Mat, 0, Stride> b(B, br, bc, Stride(ldb));
  if (!trans_a && !trans_b) c.noalias() += alpha * a * b;
  else if (trans_a && !trans_b) c.noalias() += alpha * a.transpose() * b;
  else if (!trans_a && trans_b) c.noalias() += alpha * a * b.transpose();
  else c.noalias() += alpha * a.transpose() * b.transpose();
}

#ifdef COTREG_HAVE_OPENBLAS
namespace {
void blas(bool ta, bool tb, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
          const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  cblas_sgemm(CblasRowMajor, ta ? CblasTrans : CblasNoTrans, tb ? CblasTrans : CblasNoTrans, M, N, K, alpha, A,
              lda, B, ldb, beta, C, ldc);
}
void blas(bool ta, bool tb, int64_t M, int64_t N, int64_t K, double alpha, const double* A, int64_t lda,
          const double* B, int64_t ldb, double beta, double* C, int64_t ldc) {
  cblas_dgemm(CblasRowMajor, ta ? CblasTrans : CblasNoTrans, tb ? CblasTrans : CblasNoTrans, M, N, K, alpha, A,
              lda, B, ldb, beta, C, ldc);
}
// OpenBLAS runs single-threaded; gemm() parallelises over fixed-size blocks of C itself, so
// the block boundaries (and thus every rounding) do not depend on the thread count.
const bool g_threads_init = [] {
  openblas_set_num_threads(1);
  return true;
}();
}  // namespace
#endif

namespace {
std::atomic<GemmBackend> g_backend{GemmBackend::kEigen};

template <typename T>
void gemm_serial(bool ta, bool tb, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda, const T* B,
                 int64_t ldb, T beta, T* C, int64_t ldc) {
#ifdef COTREG_HAVE_OPENBLAS
  if (K > 0 && g_backend.load(std::memory_order_relaxed) == GemmBackend::kOpenBLAS) {
    (void)g_threads_init;
    blas(ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
    return;
  }
#endif
  gemm_eigen(ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}
}  // namespace

void gemm_set_backend(GemmBackend b) {
#ifndef COTREG_HAVE_OPENBLAS
  COTREG_CHECK(b == GemmBackend::kEigen, "gemm_set_backend: built without OpenBLAS (COTREG_OPENBLAS=OFF)");
#endif
  g_backend.store(b);
}
GemmBackend gemm_get_backend() { return g_backend.load(); }

template <typename T>
void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
          const T* B, int64_t ldb, T beta, T* C, int64_t ldc) {
  if (M == 0 || N == 0) return;
  // Blocks of C along its longer side, one serial GEMM each. The blocking depends only on the
  // shape, so results are bitwise identical for any thread count. About 4 blocks of >= 128
  // (multiples of 64): big enough to amortise packing, enough to balance 2 threads.
  const bool by_rows = M >= N;
  const int64_t len = by_rows ? M : N;
  const int64_t kBlock = std::max<int64_t>(128, ((len + 3) / 4 + 63) / 64 * 64);
  const int64_t nblocks = (len + kBlock - 1) / kBlock;
  if (nblocks == 1 || M * N * K < (int64_t(1) << 20)) {
    gemm_serial(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
    return;
  }
#pragma omp parallel for schedule(static)
  for (int64_t blk = 0; blk < nblocks; ++blk) {
    const int64_t s = blk * kBlock, e = std::min(len, s + kBlock);
    if (by_rows) {  // rows s..e of op(A) and C
      const T* a = trans_a ? A + s : A + s * lda;
      gemm_serial(trans_a, trans_b, e - s, N, K, alpha, a, lda, B, ldb, beta, C + s * ldc, ldc);
    } else {        // columns s..e of op(B) and C
      const T* b = trans_b ? B + s * ldb : B + s;
      gemm_serial(trans_a, trans_b, M, e - s, K, alpha, A, lda, b, ldb, beta, C + s, ldc);
    }
  }
}

const char* gemm_backend() { return g_backend.load() == GemmBackend::kOpenBLAS ? "openblas" : "eigen"; }

void gemm_set_num_threads(int n) {
#ifdef COTREG_HAVE_OPENMP
  omp_set_num_threads(n);
#endif
}

#define COTREG_INSTANTIATE(T)                                                                           \
  template void gemm<T>(bool, bool, int64_t, int64_t, int64_t, T, const T*, int64_t, const T*, int64_t, T, \
                        T*, int64_t);                                                                   \
  template void gemm_eigen<T>(bool, bool, int64_t, int64_t, int64_t, T, const T*, int64_t, const T*,       \
                              int64_t, T, T*, int64_t);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag
