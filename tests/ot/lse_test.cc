#include "ot/lse.h"

#include <gtest/gtest.h>

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <limits>
#include <random>

namespace cotreg::ot {
namespace {

// max_change is the inner loops' convergence and drift test (vectorised, branch-free); its
// rules, each at a position in a packet body and in the scalar tail (n = 19).
TEST(MaxChange, IgnoresEntriesEmptyInBothAndNaNAndSeesOneSidedInfinity) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  for (const long at : {3L, 17L}) {
    Vec<double> a = Vec<double>::LinSpaced(19, 0, 1), b = a;
    b[5] += 0.25;  // the largest finite change
    b[11] -= 0.125;
    EXPECT_EQ(max_change(a, b), 0.25);
    Vec<double> e = a, f = b;
    e[at] = f[at] = -inf;  // an empty row on both sides: not a change
    EXPECT_EQ(max_change(e, f), 0.25);
    e[at] = nan;  // a NaN difference is ignored
    EXPECT_EQ(max_change(e, f), 0.25);
    e[at] = 0.5;  // a row that became empty: infinite change
    EXPECT_EQ(max_change(e, f), inf);
    EXPECT_EQ(max_change(f, e), inf);
    e[at] = f[at] = inf;  // +inf on both sides (inf - inf is NaN): not a change
    EXPECT_EQ(max_change(e, f), 0.25);
  }
  EXPECT_EQ(max_change(Vec<double>(), Vec<double>()), 0.0);
}

TEST(MaxChange, MatchesTheScalarLoopOnRandomVectors) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-100, 100);
  for (const long n : {1L, 8L, 33L, 1000L}) {
    Vec<double> a(n), b(n);
    for (long i = 0; i < n; ++i) a[i] = U(rng), b[i] = U(rng);
    double ref = 0;
    for (long i = 0; i < n; ++i) ref = std::max(ref, std::abs(a[i] - b[i]));
    EXPECT_EQ(max_change(a, b), ref) << n;
    const Vec<float> af = a.cast<float>(), bf = b.cast<float>();
    float reff = 0;
    for (long i = 0; i < n; ++i) reff = std::max(reff, std::abs(af[i] - bf[i]));
    EXPECT_EQ(max_change(af, bf), reff) << n;
  }
}

// for_each_index / for_each_row_block: the same results below and above the threading
// threshold, on 1 and 2 threads, and inside a parallel region (where they open none).
TEST(ForEach, EveryIndexAndRowRunsOnceWhateverTheThreads) {
  for (const long work : {10L, kLseParallelMin}) {
    for (const int threads : {1, 2}) {
#ifdef COTREG_HAVE_OPENMP
      omp_set_num_threads(threads);
#endif
      std::vector<int> hits(1000, 0), rows(1000, 0);
      for_each_index(1000, work, [&](long k) { ++hits[k]; });
      for_each_row_block(1000, work, [&](long r0, long r1) {
        for (long r = r0; r < r1; ++r) ++rows[r];
      });
      for (long k = 0; k < 1000; ++k) {
        ASSERT_EQ(hits[k], 1) << work << " " << threads;
        ASSERT_EQ(rows[k], 1) << work << " " << threads;
      }
    }
  }
#ifdef COTREG_HAVE_OPENMP
  omp_set_num_threads(2);
  int in_region = 0;
#pragma omp parallel num_threads(2) reduction(+ : in_region)
  {
    EXPECT_FALSE(threaded(kLseParallelMin));  // inside an active region: no nested one
    in_region = 1;
  }
  EXPECT_EQ(in_region, omp_get_max_threads() > 1 ? 2 : 1);
#endif
}

}  // namespace
}  // namespace cotreg::ot
