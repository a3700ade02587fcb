// test::OmpThreads: run a scope with n OpenMP threads, restoring the previous count. ctest runs
// every test with OMP_NUM_THREADS=1, so a test about thread-count independence must set 2 itself.
#pragma once

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

namespace cotreg::test {

struct OmpThreads {
  int saved = 1;
  explicit OmpThreads(int n) {
#ifdef COTREG_HAVE_OPENMP
    saved = omp_get_max_threads();
    omp_set_num_threads(n);
#endif
  }
  ~OmpThreads() {
#ifdef COTREG_HAVE_OPENMP
    omp_set_num_threads(saved);
#endif
  }
  OmpThreads(const OmpThreads&) = delete;
  OmpThreads& operator=(const OmpThreads&) = delete;
};

}  // namespace cotreg::test
