#include "ot/gemm.h"

#include <gtest/gtest.h>

#include <Eigen/Core>

namespace cotreg::ot {
namespace {

Mat<double> random_mat(long r, long c, unsigned seed) {
  std::srand(seed);
  return Mat<double>::Random(r, c);
}

// Every transpose combination equals the plain Eigen product, for a one-block product and for
// one cut into column blocks (n = 1024: blocks of 512).
TEST(OtGemm, MatchesThePlainProductInEveryTransposeCase) {
  for (long n : {40L, 1024L}) {
    const long m = n == 40 ? 30 : 64, k = n == 40 ? 20 : 300;
    for (int t = 0; t < 4; ++t) {
      const bool ta = t & 1, tb = t & 2;
      const Mat<double> A = ta ? random_mat(k, m, 1) : random_mat(m, k, 1);
      const Mat<double> B = tb ? random_mat(n, k, 2) : random_mat(k, n, 2);
      Mat<double> C = random_mat(m, n, 3);
      const Mat<double> C0 = C;
      gemm<double>(ta, tb, 0.5, A, B, 2.0, C);
      const Mat<double> ref = 0.5 * (ta ? Mat<double>(A.transpose()) : A) * (tb ? Mat<double>(B.transpose()) : B) + 2.0 * C0;
      EXPECT_LT((C - ref).cwiseAbs().maxCoeff(), 1e-12 * k) << "n " << n << " case " << t;
    }
  }
}

// Eigen's thread count is process-global: gemm must hand back the caller's setting. It used to
// reset it to "follow OpenMP", which switched Eigen's own threaded GEMM on for every later
// product in the process (training after a validation then depended on the thread count).
TEST(OtGemm, LeavesEigensThreadSettingAsItFoundIt) {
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

}  // namespace
}  // namespace cotreg::ot
