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

// Items 3 and 7 of 50 throw: whichever fails first, the error of item 3 comes out, as in the
// plain loop (which stops there). Every item before 3 runs once; items after a failure may be
// skipped in the parallel loop (the plain loop runs none).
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
      for (size_t k = 0; k < hits.size(); ++k) {
        if (k <= 3) {
          EXPECT_EQ(hits[k], 1) << k;
        } else {
          EXPECT_LE(hits[k], parallel ? 1 : 0) << k;
        }
      }
    }
  }
}

// A failure early on skips the items not yet started: with one thread, item 0 fails and none of
// the other 999 runs (the loop hands items out in order).
TEST(ParallelForDynamic, ItemsAfterAFailureAreSkipped) {
  const test::OmpThreads threads(1);
  int ran = 0;
  const std::string msg = test::error_message([&] {
    parallel_for_dynamic(1000, true, [&](long k) {
      ++ran;
      if (k == 0) throw Error("item 0");
    });
  });
  EXPECT_EQ(msg, "item 0");
  EXPECT_EQ(ran, 1);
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
