#include "ot/types.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace cotreg::ot {
namespace {

template <typename T>
Vec<T> edge_values() {
  const T nan = std::numeric_limits<T>::quiet_NaN(), lo = ExpFlushOp<T>::lo();
  Vec<T> x(12);
  x << neg_inf<T>(), T(-1000), lo - T(0.01), lo + T(0.01), T(-50), T(-1), T(0), T(1e-3), T(1), T(30), nan, T(-0.5);
  return x;
}

template <typename T>
void check_edges(T rel_tol) {
  const Vec<T> x = edge_values<T>();
  const Vec<T> fast = exp_flush(x), libm = exp_flush_libm(x);
  for (long i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i])) {
      EXPECT_TRUE(std::isnan(fast[i]));
      EXPECT_TRUE(std::isnan(libm[i]));
    } else if (x[i] < ExpFlushOp<T>::lo()) {
      EXPECT_EQ(fast[i], T(0)) << x[i];  // exactly 0, not Eigen's saturated smallest normal
      EXPECT_EQ(libm[i], T(0)) << x[i];
    } else {
      EXPECT_EQ(libm[i], std::exp(x[i]));
      EXPECT_NEAR(fast[i] / std::exp(x[i]), T(1), rel_tol) << x[i];
      EXPECT_GT(fast[i], T(0));
    }
  }
}

TEST(ExpFlush, ZerosBelowTheNormalRangeNaNStaysAndTheRestIsExp) {
  check_edges<double>(4 * std::numeric_limits<double>::epsilon());  // pexp: within a few ulp
  check_edges<float>(4 * std::numeric_limits<float>::epsilon());
}

TEST(ExpFlush, AnEntryHasOneValueWhicheverOfEigensLoopsReachesIt) {
  // Eigen takes a vector's head and tail one coefficient at a time and the body in packets; the
  // scalar call runs the packet formula, so every offset and length gives the same bits.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-720, 5);
  Vec<double> x(61);
  for (long i = 0; i < x.size(); ++i) x[i] = U(rng);
  const Vec<double> whole = exp_flush(x);
  for (long off : {1, 3, 5, 7, 9})
    for (long len : {1, 2, 11, 40}) {
      const Vec<double> part = exp_flush(x.segment(off, len));
      for (long i = 0; i < len; ++i) EXPECT_EQ(part[i], whole[off + i]) << off << " " << len << " " << i;
    }
  const ExpFlushOp<double> op;
  for (long i = 0; i < x.size(); ++i) EXPECT_EQ(op(x[i]), whole[i]);
}

// What the packet formulas promise against glibc. exp_avx512 / log_avx512 (builds with AVX-512):
// 1 ulp, subnormals included. Eigen's pexp / plog elsewhere (measured with -mavx2 -mfma and
// -msse2): pexp 2 ulp; plog 1 ulp on normal inputs, but it raises subnormals to the smallest
// normal first, so the log test stays in the normal range there.
#ifdef EIGEN_VECTORIZE_AVX512
constexpr double kExpUlps = 1, kLogLowest = -744;
#else
constexpr double kExpUlps = 2, kLogLowest = -708;
#endif

// |got - want| in units of the last place of want (the spacing of doubles at want).
double ulps(double got, double want) {
  if (got == want) return 0;
  const double a = std::abs(want);
  return std::abs(got - want) / (std::nextafter(a, std::numeric_limits<double>::infinity()) - a);
}

TEST(ExpFlush, IsWithinItsUlpBoundOfGlibcOverTheWholeNormalRange) {
  // 200 000 points uniform over [lo, 709.7] and 20 000 in [-1e-3, 1e-3] (r near 0, result near 1).
  // Measured: at most 1 ulp from glibc's exp with exp_avx512, 2 with Eigen's pexp.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> wide(ExpFlushOp<double>::lo(), 709.7), narrow(-1e-3, 1e-3);
  Vec<double> x(220000);
  for (long i = 0; i < x.size(); ++i) x[i] = i < 200000 ? wide(rng) : narrow(rng);
  const Vec<double> y = exp_flush(x);
  double worst = 0;
  for (long i = 0; i < x.size(); ++i) worst = std::max(worst, ulps(y[i], std::exp(x[i])));
  EXPECT_LE(worst, kExpUlps);
  const Vec<double> big = (Vec<double>(3) << 709.8, 1000.0, std::numeric_limits<double>::infinity()).finished();
  EXPECT_TRUE((exp_flush(big).array() == std::numeric_limits<double>::infinity()).all());  // overflow: inf
}

TEST(LogFast, IsWithinOneUlpOfGlibcUpToTheLargestDouble) {
  // x = e^t for t uniform in [-744, 709] (subnormals included; from -708 with Eigen's plog) and
  // 20 000 points within 1e-4 of 1 (the result near 0, where relative accuracy is hardest).
  // Measured: at most 1 ulp from glibc.
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> t(kLogLowest, 709), near1(-1e-4, 1e-4);
  Eigen::ArrayXd x(220000);
  for (long i = 0; i < x.size(); ++i) x[i] = i < 200000 ? std::exp(t(rng)) : 1 + near1(rng);
  const Eigen::ArrayXd y = log_fast(x);
  double worst = 0;
  for (long i = 0; i < x.size(); ++i) worst = std::max(worst, ulps(y[i], std::log(x[i])));
  EXPECT_LE(worst, 1.0);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  Eigen::ArrayXd e(7);
  e << 0.0, -1.0, inf, nan, 1.0, std::numeric_limits<double>::max(), std::numeric_limits<double>::denorm_min();
  const Eigen::ArrayXd le = log_fast(e);
  EXPECT_EQ(le[0], -inf);
  EXPECT_TRUE(std::isnan(le[1]));
  EXPECT_EQ(le[2], inf);
  EXPECT_TRUE(std::isnan(le[3]));
  EXPECT_EQ(le[4], 0.0);
  EXPECT_LE(ulps(le[5], std::log(e[5])), 1.0);
  if (kLogLowest < -708) {  // the smallest subnormal
    EXPECT_LE(ulps(le[6], std::log(e[6])), 1.0);
  }
  // The scalar call (Eigen's head and tail loops) runs the packet formula: the same bits.
  const LogFastOp<double> op;
  for (long i = 0; i < 1000; ++i) EXPECT_EQ(op(x[i]), y[i]);
  // float: Eigen's plog, a few ulp.
  std::uniform_real_distribution<float> tf(-80, 80);
  Eigen::ArrayXf xf(1000);
  for (long i = 0; i < xf.size(); ++i) xf[i] = std::exp(tf(rng));
  const Eigen::ArrayXf yf = log_fast(xf);
  for (long i = 0; i < xf.size(); ++i) EXPECT_NEAR(yf[i], std::log(xf[i]), 4e-7f * std::max(1.f, std::abs(std::log(xf[i]))));
}

}  // namespace
}  // namespace cotreg::ot
