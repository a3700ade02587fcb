#include "autograd/gemm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

#include "autograd/tensor.h"

namespace cotreg::ag {
namespace {

// Naive triple loop reference.
void gemm_naive(bool ta, bool tb, int M, int N, int K, double alpha, const double* A, const double* B, double beta,
                double* C) {
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      double s = 0;
      for (int k = 0; k < K; ++k) s += (ta ? A[k * M + i] : A[i * K + k]) * (tb ? B[j * K + k] : B[k * N + j]);
      C[i * N + j] = alpha * s + beta * C[i * N + j];
    }
}

std::vector<GemmBackend> backends() {
#ifdef COTREG_HAVE_OPENBLAS
  return {GemmBackend::kEigen, GemmBackend::kOpenBLAS};
#else
  return {GemmBackend::kEigen};
#endif
}

TEST(Gemm, AllTransposeCombinationsMatchNaive) {
  const int M = 37, N = 29, K = 41;
  for (GemmBackend be : backends()) {
  gemm_set_backend(be);
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      TensorD A = TensorD::randn({M * K}, 1), B = TensorD::randn({K * N}, 2), C0 = TensorD::randn({M * N}, 3);
      TensorD C1 = C0.clone(), C2 = C0.clone(), C3 = C0.clone();
      gemm_naive(ta, tb, M, N, K, 0.7, A.data(), B.data(), 0.3, C1.data());
      gemm<double>(ta, tb, M, N, K, 0.7, A.data(), ta ? M : K, B.data(), tb ? K : N, 0.3, C2.data(), N);
      gemm_eigen<double>(ta, tb, M, N, K, 0.7, A.data(), ta ? M : K, B.data(), tb ? K : N, 0.3, C3.data(), N);
      for (int i = 0; i < M * N; ++i) {
        EXPECT_NEAR(C2.data()[i], C1.data()[i], 1e-12) << "ta=" << ta << " tb=" << tb << " i=" << i;
        EXPECT_NEAR(C3.data()[i], C1.data()[i], 1e-12) << "ta=" << ta << " tb=" << tb << " i=" << i;
      }
    }
  }
  gemm_set_backend(GemmBackend::kEigen);
}

TEST(Gemm, EmptyInnerDimensionGivesBetaTimesC) {
  // K = 0: op(A) op(B) is the zero matrix, so C = beta C (beta 0: zeros, whatever C held).
  for (GemmBackend be : backends()) {
    gemm_set_backend(be);
    for (double beta : {0.0, 0.5}) {
      std::vector<double> C(6, 3.0);
      const double dummy = 1.0;
      gemm<double>(false, false, 2, 3, 0, 1.0, &dummy, 1, &dummy, 3, beta, C.data(), 3);
      for (double c : C) EXPECT_EQ(c, 3.0 * beta) << "beta " << beta;
    }
  }
  gemm_set_backend(GemmBackend::kEigen);
}

TEST(Gemm, BlockedLargeProductsMatchNaiveForBothSplitDirections) {
  // M >= N splits rows, M < N splits columns; both with transposes.
  for (GemmBackend be : backends()) {
    gemm_set_backend(be);
    for (auto [M, N, K] : {std::make_tuple(700, 90, 40), std::make_tuple(60, 650, 50)})
      for (int ta = 0; ta < 2; ++ta)
        for (int tb = 0; tb < 2; ++tb) {
          TensorD A = TensorD::randn({M * K}, 1), B = TensorD::randn({K * N}, 2), C0 = TensorD::randn({M * N}, 3);
          TensorD C1 = C0.clone(), C2 = C0.clone();
          gemm_naive(ta, tb, M, N, K, 1.0, A.data(), B.data(), 1.0, C1.data());
          gemm<double>(ta, tb, M, N, K, 1.0, A.data(), ta ? M : K, B.data(), tb ? K : N, 1.0, C2.data(), N);
          double err = 0;
          for (int i = 0; i < M * N; ++i) err = std::max(err, std::abs(C2.data()[i] - C1.data()[i]));
          EXPECT_LT(err, 1e-11) << gemm_backend() << " M=" << M << " N=" << N << " ta=" << ta << " tb=" << tb;
        }
  }
  gemm_set_backend(GemmBackend::kEigen);
}

TEST(Gemm, SameResultForOneAndTwoThreads) {
  const int M = 300, N = 256, K = 256;
  for (GemmBackend be : backends()) {
  gemm_set_backend(be);
  Tensor A = Tensor::randn({M, K}, 1), B = Tensor::randn({K, N}, 2);
  Tensor C1 = Tensor::zeros({M, N}), C2 = Tensor::zeros({M, N});
  gemm_set_num_threads(1);
  gemm<float>(false, true, M, N, K, 1.f, A.data(), K, B.data(), K, 0.f, C1.data(), N);
  gemm_set_num_threads(2);
  gemm<float>(false, true, M, N, K, 1.f, A.data(), K, B.data(), K, 0.f, C2.data(), N);
  EXPECT_EQ(C1.to_vector(), C2.to_vector()) << gemm_backend();
  }
  gemm_set_backend(GemmBackend::kEigen);
}

// Naive reference on strided storage: element (r, c) of a row-major matrix with leading dimension
// ld.
void gemm_naive_ld(bool ta, bool tb, int M, int N, int K, double alpha, const double* A, int lda,
                   const double* B, int ldb, double beta, double* C, int ldc) {
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      double s = 0;
      for (int k = 0; k < K; ++k)
        s += (ta ? A[k * lda + i] : A[i * lda + k]) * (tb ? B[j * ldb + k] : B[k * ldb + j]);
      C[i * ldc + j] = alpha * s + beta * C[i * ldc + j];
    }
}

// A, B and C as blocks of wider buffers (leading dimensions above the row length), for a serial
// shape and for blocked shapes split by rows and by columns: the padding stays untouched.
TEST(Gemm, LeadingDimensionsWiderThanTheRowsAreHonoured) {
  for (GemmBackend be : backends()) {
    gemm_set_backend(be);
    for (auto [M, N, K] :
         {std::make_tuple(9, 7, 5), std::make_tuple(700, 90, 40), std::make_tuple(60, 650, 50)})
      for (int ta = 0; ta < 2; ++ta)
        for (int tb = 0; tb < 2; ++tb) {
          const int lda = (ta ? M : K) + 3, ldb = (tb ? K : N) + 5, ldc = N + 2;
          TensorD A = TensorD::randn({(ta ? K : M) * lda}, 1),
                  B = TensorD::randn({(tb ? N : K) * ldb}, 2);
          TensorD C0 = TensorD::randn({M * ldc}, 3);
          TensorD C1 = C0.clone(), C2 = C0.clone();
          gemm_naive_ld(ta, tb, M, N, K, 0.7, A.data(), lda, B.data(), ldb, 0.3, C1.data(), ldc);
          gemm<double>(ta, tb, M, N, K, 0.7, A.data(), lda, B.data(), ldb, 0.3, C2.data(), ldc);
          double err = 0;
          for (int i = 0; i < M * ldc; ++i)
            err = std::max(err, std::abs(C2.data()[i] - C1.data()[i]));
          EXPECT_LT(err, 1e-11) << gemm_backend() << " M=" << M << " N=" << N << " ta=" << ta
                                << " tb=" << tb;
        }
  }
  gemm_set_backend(GemmBackend::kEigen);
}

// beta = 0 means C is output only (as in BLAS): NaN or garbage in it must not leak into the result
// (an uninitialised TensorT::empty buffer is passed so).
TEST(Gemm, BetaZeroOverwritesNaNInC) {
  for (GemmBackend be : backends()) {
    gemm_set_backend(be);
    const int M = 6, N = 5, K = 4;
    TensorD A = TensorD::randn({M * K}, 1), B = TensorD::randn({K * N}, 2);
    std::vector<double> C(M * N, std::nan("")), ref(M * N, 0.0);
    gemm_naive(false, false, M, N, K, 1.0, A.data(), B.data(), 0.0, ref.data());
    gemm<double>(false, false, M, N, K, 1.0, A.data(), K, B.data(), N, 0.0, C.data(), N);
    for (int i = 0; i < M * N; ++i)
      EXPECT_NEAR(C[i], ref[i], 1e-12) << gemm_backend() << " i=" << i;
  }
  gemm_set_backend(GemmBackend::kEigen);
}

}  // namespace
}  // namespace cotreg::ag
