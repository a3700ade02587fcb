#include "common/parallel.h"

#include <gtest/gtest.h>

#include <new>
#include <string>
#include <vector>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"

namespace cotreg {
namespace {

TEST(ParallelForDynamic, RunsEveryIndexOnceInParallelAndInAPlainLoop) {
  const test::OmpThreads threads(2);
  for (const bool parallel : {false, true}) {
    std::vector<int> hits(1000, 0);
    parallel_for_dynamic(1000, parallel, [&](long k) { ++hits[static_cast<size_t>(k)]; });
    EXPECT_EQ(hits, std::vector<int>(1000, 1)) << parallel;
    parallel_for_dynamic(0, parallel, [&](long) { FAIL() << "no items"; });
  }
}

// Items 3 and 7 of 50 throw: whichever finishes first, the error of item 3 comes out, as in the
// plain loop (which stops there); the parallel loop still runs the other items.
TEST(ParallelForDynamic, RethrowsTheErrorOfTheSmallestIndexForAnyThreadCount) {
  for (const int t : {1, 2}) {
    const test::OmpThreads threads(t);
    for (const bool parallel : {false, true}) {
      std::vector<int> hits(50, 0);
      const std::string msg = test::error_message([&] {
        parallel_for_dynamic(50, parallel, [&](long k) {
          if (k == 7) throw Error("item 7");
          ++hits[static_cast<size_t>(k)];
          if (k == 3) throw Error("item 3");
        });
      });
      EXPECT_EQ(msg, "item 3") << t << " " << parallel;
      EXPECT_EQ(hits[49], parallel ? 1 : 0) << t;
      EXPECT_EQ(hits[3], 1);
    }
  }
}

TEST(ParallelForDynamic, PassesOnExceptionsOfAnyType) {
  const test::OmpThreads threads(2);
  EXPECT_THROW(parallel_for_dynamic(8, true, [](long k) {
                 if (k == 5) throw std::bad_alloc();
               }),
               std::bad_alloc);
}

}  // namespace
}  // namespace cotreg
