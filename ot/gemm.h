// C = alpha op(A) op(B) + beta C for the ot/ module's large products (the H step, Eq. 8's
// square-loss decomposition, and its backward pass). Backend chosen by gemm_set_backend(): our
// packed AVX-512 kernel for double (Kernel; builds with AVX-512 only), Eigen's own GEMM, or
// OpenBLAS when built with cotreg_blas. The default is Kernel where available, else Eigen
// (measured here single-threaded, see docs/benchmarks.md and gemm.cc). Every backend but
// OpenBLAS cuts C into fixed column blocks: results do not depend on the thread count.
#pragma once

#include "ot/types.h"

namespace cotreg::ot {

enum class GemmBackend { Eigen, OpenBlas, Kernel };

// OpenBlas is only accepted when compiled with COTREG_HAVE_OPENBLAS, Kernel only with AVX-512
// (gemm_have_kernel); else throws cotreg::Error. Kernel runs double products of at least 2^21
// multiply-adds; float and smaller products go to Eigen.
void gemm_set_backend(GemmBackend b);
GemmBackend gemm_backend();
bool gemm_have_openblas();
bool gemm_have_kernel();
// Thread count for the OpenBLAS backend (Eigen follows omp_set_num_threads).
void gemm_set_threads(int n);

// C: (m, n) = alpha op(A) op(B) + beta C; op(X) = X^T when the flag is set. C is resized when
// beta == 0. A, B and C must not alias.
template <typename T>
void gemm(bool trans_a, bool trans_b, T alpha, const Mat<T>& A, const Mat<T>& B, T beta, Mat<T>& C);

}  // namespace cotreg::ot
