#include "ot/gemm.h"

#include "common/check.h"

#ifdef COTREG_HAVE_OPENBLAS
#include <cblas.h>
#endif

#include <atomic>

namespace cotreg::ot {

namespace {
// Measured on the dev machine (docs/benchmarks.md, ot section): OpenBLAS is faster for the
// N x N by N x M products of the H step.
#ifdef COTREG_HAVE_OPENBLAS
std::atomic<GemmBackend> g_backend{GemmBackend::OpenBlas};
#else
std::atomic<GemmBackend> g_backend{GemmBackend::Eigen};
#endif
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
  if (!ta && !tb) C.noalias() += alpha * A * B;
  else if (ta && !tb) C.noalias() += alpha * A.transpose() * B;
  else if (!ta && tb) C.noalias() += alpha * A * B.transpose();
  else C.noalias() += alpha * A.transpose() * B.transpose();
}

template void gemm<float>(bool, bool, float, const Mat<float>&, const Mat<float>&, float, Mat<float>&);
template void gemm<double>(bool, bool, double, const Mat<double>&, const Mat<double>&, double, Mat<double>&);

}  // namespace cotreg::ot
