// glibc malloc settings for tensor workloads, applied at the start of a process.
//
// By default glibc serves blocks above a (dynamic, <= 32 MiB) threshold with a fresh mmap and
// returns the top of the heap to the system once 128 KiB or more of it is free, so every
// forward / backward that allocates and frees large tensors faults their pages in again (5-10 us
// per 4 KiB page on this VM) and zeroes them. With blocks up to 32 MiB from the heap and freed
// memory kept up to 512 MiB, the pages are reused: the peers run PyTorch with the same settings
// (../shared/peers, torch_blocks_bench.py and pot_coupled_ot.py `tune_malloc`). Measured on
// `cotreg train` and one-pass `cotreg register` (docs/benchmarks.md, "Session 16": 14 % and 20 %
// of wall time, peak RSS +9 % in training).
#pragma once

#include <cstdlib>

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace cotreg {

// Returns true when the settings were applied; false off glibc, or when the environment sets
// MALLOC_MMAP_THRESHOLD_ or MALLOC_TRIM_THRESHOLD_ (glibc applied the user's values: kept).
inline bool tune_malloc_for_tensors() {
#ifdef __GLIBC__
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") || std::getenv("MALLOC_TRIM_THRESHOLD_")) return false;
  return mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024) == 1 && mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024) == 1;
#else
  return false;
#endif
}

}  // namespace cotreg
