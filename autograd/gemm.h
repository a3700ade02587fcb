// Row-major GEMM used by every matmul-like op: C = alpha * op(A) op(B) + beta * C,
// op(X) = X or X^T. OpenBLAS (cblas_sgemm/dgemm) when built with COTREG_HAVE_OPENBLAS,
// else Eigen's GEMM (see docs/decisions.md: OpenBLAS measured faster on these shapes).
#pragma once

#include <cstdint>

namespace cotreg::ag {

// A: (M, K) or (K, M) if trans_a, leading dimension lda; B: (K, N) or (N, K) if trans_b; C: (M, N).
template <typename T>
void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
          const T* B, int64_t ldb, T beta, T* C, int64_t ldc);

// Eigen-only GEMM with the same contract (the naive/alternative reference for tests + benchmarks).
template <typename T>
void gemm_eigen(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
                const T* B, int64_t ldb, T beta, T* C, int64_t ldc);

// Which serial GEMM gemm() calls per block. Default: kEigen (measured faster than OpenBLAS
// 0.3.21 on this machine's shapes, see docs/benchmarks.md); kOpenBLAS needs COTREG_HAVE_OPENBLAS.
enum class GemmBackend { kEigen, kOpenBLAS };
void gemm_set_backend(GemmBackend b);
GemmBackend gemm_get_backend();
const char* gemm_backend();  // "eigen" or "openblas"
// Threads gemm() may use (it parallelises over blocks of C with OpenMP; OpenBLAS itself runs
// single-threaded). Same as omp_set_num_threads.
void gemm_set_num_threads(int n);

}  // namespace cotreg::ag
