#include "autograd/gemm.h"

#include <Eigen/Core>

#include <algorithm>

#ifdef COTREG_HAVE_OPENBLAS
#include <cblas.h>
#endif
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

namespace cotreg::ag {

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
template <typename T>
void gemm_serial(bool ta, bool tb, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda, const T* B,
                 int64_t ldb, T beta, T* C, int64_t ldc) {
#ifndef COTREG_HAVE_OPENBLAS
  // Same reason: Eigen's own GEMM threading would make results depend on the thread count.
  static const bool eigen_serial = [] { Eigen::setNbThreads(1); return true; }();
  (void)eigen_serial;
#else
  if (K > 0) {
    (void)g_threads_init;
    blas(ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
    return;
  }
#endif
  gemm_eigen(ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}
}  // namespace

template <typename T>
void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
          const T* B, int64_t ldb, T beta, T* C, int64_t ldc) {
  if (M == 0 || N == 0) return;
  // Blocks of C of a fixed size along its longer side, one serial GEMM each: results are
  // bitwise identical for any thread count (each block is the same call either way).
  constexpr int64_t kBlock = 128;
  const bool by_rows = M >= N;
  const int64_t len = by_rows ? M : N;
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

const char* gemm_backend() {
#ifdef COTREG_HAVE_OPENBLAS
  return "openblas";
#else
  return "eigen";
#endif
}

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
