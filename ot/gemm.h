// C = alpha op(A) op(B) + beta C for the ot/ module's large products (the H step, Eq. 8's
// square-loss decomposition, and its backward pass). Backend chosen by gemm_set_backend():
// Eigen's own GEMM (OpenMP-threaded) or OpenBLAS when built with cotreg_blas. The default is
// Eigen (measured faster here single-threaded, see docs/benchmarks.md and gemm.cc).
#pragma once

#include "ot/types.h"

namespace cotreg::ot {

enum class GemmBackend { Eigen, OpenBlas };

// OpenBlas is only accepted when compiled with COTREG_HAVE_OPENBLAS (else throws cotreg::Error).
void gemm_set_backend(GemmBackend b);
GemmBackend gemm_backend();
bool gemm_have_openblas();
// Thread count for the OpenBLAS backend (Eigen follows omp_set_num_threads).
void gemm_set_threads(int n);

// C: (m, n) = alpha op(A) op(B) + beta C; op(X) = X^T when the flag is set. C is resized when
// beta == 0. A, B and C must not alias.
template <typename T>
void gemm(bool trans_a, bool trans_b, T alpha, const Mat<T>& A, const Mat<T>& B, T beta, Mat<T>& C);

}  // namespace cotreg::ot
