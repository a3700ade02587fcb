// parallel_for_dynamic: an OpenMP loop over independent items whose body may throw.
#pragma once

#include <atomic>
#include <exception>
#include <vector>

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"

namespace cotreg {

// --threads of every command and experiment: 0 (OMP_NUM_THREADS, else all cores) ..
// kMaxThreads, else cotreg::Error; sets OpenMP's thread count. libgomp crashes creating 100000
// threads, and no machine this runs on has 1024 cores.
constexpr int kMaxThreads = 1024;
inline void set_thread_count(int threads) {
  COTREG_CHECK(threads >= 0 && threads <= kMaxThreads,
               "--threads must be in [0, " << kMaxThreads << "] (0 = OMP_NUM_THREADS / all), got "
                                           << threads);
#ifdef COTREG_HAVE_OPENMP
  if (threads > 0) omp_set_num_threads(threads);
#endif
}

// fn(k) for k in [0, n): `#pragma omp parallel for schedule(dynamic, 1)` when `parallel` (and
// OpenMP is built in), else a plain loop. An exception must not leave an OpenMP region (the
// process would end in std::terminate, whatever the thread count), so each item's exception is
// caught and, after the loop, the one of the smallest k is rethrown: the error the plain loop
// stops at, for any thread count. Once item j has failed, items after j that have not started
// are skipped (they cannot change which error comes out); items before j all run.
template <typename Fn>
void parallel_for_dynamic(long n, bool parallel, Fn&& fn) {
  if (!parallel) {
    for (long k = 0; k < n; ++k) fn(k);
    return;
  }
  std::vector<std::exception_ptr> errors(static_cast<size_t>(n > 0 ? n : 0));
  std::atomic<long> first_failed(n);
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(dynamic, 1)
#endif
  for (long k = 0; k < n; ++k) {
    if (k > first_failed.load(std::memory_order_relaxed)) continue;
    try {
      fn(k);
    } catch (...) {
      errors[static_cast<size_t>(k)] = std::current_exception();
      long f = first_failed.load(std::memory_order_relaxed);
      while (k < f && !first_failed.compare_exchange_weak(f, k, std::memory_order_relaxed)) {
      }
    }
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace cotreg
