#include "ot/gemm.h"

#include "common/check.h"
#include "tests/omp_threads.h"

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <cmath>
#include <cstdio>
#include <tuple>
#include <vector>

namespace cotreg::ot {
namespace {

Mat<double> random_mat(long r, long c, unsigned seed) {
  std::srand(seed);
  return Mat<double>::Random(r, c);
}

// Selects the kernel and returns true; in a build without AVX-512 checks instead that asking for
// it is refused with an error, and returns false.
bool select_kernel() {
  if (gemm_have_kernel()) {
    gemm_set_backend(GemmBackend::Kernel);
    return true;
  }
  EXPECT_THROW(gemm_set_backend(GemmBackend::Kernel), Error);
  return false;
}

std::vector<GemmBackend> backends() {
  std::vector<GemmBackend> b{GemmBackend::Eigen};
  if (gemm_have_kernel()) b.push_back(GemmBackend::Kernel);
  return b;
}

// Every transpose combination equals the plain Eigen product, for a one-block product and for
// one cut into column blocks (n = 1024: blocks of 512), with each backend. 157 x 203 x 517 (16.5M
// multiply-adds, one block) leaves partial register tiles (157 = 6 x 24 + 13, 203 = 25 x 8 + 3),
// a partial A block (157 = 144 + 13) and a partial k block (517 = 2 x 256 + 5) for the kernel;
// 64 x 1024 x 300 runs it per column block.
TEST(OtGemm, MatchesThePlainProductInEveryTransposeCase) {
  const GemmBackend before = gemm_backend();
  for (const GemmBackend backend : backends())
  for (const auto& [m, n, k] : {std::tuple{30L, 40L, 20L}, std::tuple{64L, 1024L, 300L}, std::tuple{157L, 203L, 517L}}) {
    gemm_set_backend(backend);
    for (int t = 0; t < 4; ++t) {
      const bool ta = t & 1, tb = t & 2;
      const Mat<double> A = ta ? random_mat(k, m, 1) : random_mat(m, k, 1);
      const Mat<double> B = tb ? random_mat(n, k, 2) : random_mat(k, n, 2);
      Mat<double> C = random_mat(m, n, 3);
      const Mat<double> C0 = C;
      gemm<double>(ta, tb, 0.5, A, B, 2.0, C);
      const Mat<double> ref = 0.5 * (ta ? Mat<double>(A.transpose()) : A) * (tb ? Mat<double>(B.transpose()) : B) + 2.0 * C0;
      EXPECT_LT((C - ref).cwiseAbs().maxCoeff(), 1e-12 * k) << m << "x" << n << "x" << k << " case " << t << " backend " << int(backend);
    }
  }
  gemm_set_backend(before);
}

// The kernel's blocking is a function of the sizes: 1 and 2 threads give the same bits (the
// column blocks of 512 at n = 1024 run on different threads).
TEST(OtGemm, KernelResultDoesNotDependOnTheThreadCount) {
  const GemmBackend before = gemm_backend();
  if (!select_kernel()) return;  // no AVX-512: the request was refused (checked)
  const Mat<double> A = random_mat(300, 260, 6), B = random_mat(260, 1024, 7);
  std::vector<Mat<double>> out;
  for (int threads : {1, 2}) {
    test::OmpThreads scope(threads);
    Mat<double> C;
    gemm<double>(false, false, 1.0, A, B, 0.0, C);
    out.push_back(C);
  }
  EXPECT_EQ(out[0], out[1]);
  gemm_set_backend(before);
}

// Eigen's thread count is process-global: gemm must hand back the caller's setting. It used to
// reset it to "follow OpenMP", which switched Eigen's own threaded GEMM on for every later
// product in the process (training after a validation then depended on the thread count).
TEST(OtGemm, LeavesEigensThreadSettingAsItFoundIt) {
#ifndef EIGEN_HAS_OPENMP
  GTEST_SKIP() << "Eigen built without OpenMP has no thread setting (nbThreads() is always 1)";
#endif
  const int before = Eigen::nbThreads();
  Eigen::setNbThreads(3);
  const Mat<double> A = random_mat(30, 20, 4), B = random_mat(20, 40, 5);
  Mat<double> C;
  gemm<double>(false, false, 1.0, A, B, 0.0, C);
  EXPECT_EQ(Eigen::nbThreads(), 3);
  Eigen::setNbThreads(1);
  gemm<double>(false, false, 1.0, A, B, 0.0, C);
  EXPECT_EQ(Eigen::nbThreads(), 1);
  Eigen::setNbThreads(before);
}

// A row in a partial register tile (the kernel's last 23 of 47 rows) gets the bits it gets in a
// full one (48 rows): both add alpha acc to C in one fused multiply-add.
TEST(OtGemm, KernelRowsInAPartialTileGetTheBitsOfAFullTile) {
  const GemmBackend before = gemm_backend();
  if (!select_kernel()) return;  // no AVX-512: the request was refused (checked)
  const Mat<double> A = random_mat(48, 256, 8), B = random_mat(256, 261, 9), C0 = random_mat(48, 261, 10);
  Mat<double> full = C0, part = C0.topRows(47);
  gemm<double>(false, false, 0.7, A, B, 1.0, full);
  gemm<double>(false, false, 0.7, Mat<double>(A.topRows(47)), B, 1.0, part);
  EXPECT_EQ(part, full.topRows(47));
  gemm_set_backend(before);
}

// Rounding: on a 512 x 512 x 512 product of positive entries (no cancellation, so relative error
// means something) the kernel and Eigen against a long-double sum, on every 3rd row of every 7th
// column. Measured: kernel 1.1e-15, Eigen 1.5e-15 relative (printed); the bound is 4e-15 (sqrt(512) ulp
// would be 5e-15).
TEST(OtGemm, KernelErrorIsAFewUlpOnAPositiveProduct) {
  const GemmBackend before = gemm_backend();
  if (!select_kernel()) return;  // no AVX-512: the request was refused (checked)
  const long n = 512;
  const Mat<double> A = random_mat(n, n, 11).cwiseAbs(), B = random_mat(n, n, 12).cwiseAbs();
  Mat<double> K;
  gemm<double>(false, false, 1.0, A, B, 0.0, K);
  const Mat<double> E = A * B;
  double err_k = 0, err_e = 0;
  for (long j = 0; j < n; j += 7)
    for (long i = 0; i < n; i += 3) {
      long double s = 0;
      for (long p = 0; p < n; ++p) s += static_cast<long double>(A(i, p)) * B(p, j);
      err_k = std::max(err_k, double(std::abs(K(i, j) - s) / s));
      err_e = std::max(err_e, double(std::abs(E(i, j) - s) / s));
    }
  std::printf("max relative error against long double: kernel %.2e, Eigen %.2e\n", err_k, err_e);
  EXPECT_LT(err_k, 4e-15);
  gemm_set_backend(before);
}

}  // namespace
}  // namespace cotreg::ot
