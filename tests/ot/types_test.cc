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

}  // namespace
}  // namespace cotreg::ot
