// test::FileSizeLimit: run a scope with the process's file-size limit (RLIMIT_FSIZE) at `bytes`,
// so a write past it fails with EFBIG as a full disk fails with ENOSPC; SIGXFSZ, which would
// kill the process, is ignored meanwhile. Restores both on exit.
#pragma once

#include <sys/resource.h>

#include <csignal>

namespace cotreg::test {

struct FileSizeLimit {
  struct rlimit saved {};
  void (*saved_handler)(int) = SIG_DFL;
  bool saved_ok = false;  // the old limit was read: only then is anything changed (and restored)
  bool ok = false;        // false: the limit could not be set (the test should fail, not pass vacuously)
  explicit FileSizeLimit(rlim_t bytes) {
    saved_ok = ::getrlimit(RLIMIT_FSIZE, &saved) == 0;
    if (!saved_ok) return;
    saved_handler = std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit small = saved;
    small.rlim_cur = bytes;
    ok = ::setrlimit(RLIMIT_FSIZE, &small) == 0;
  }
  ~FileSizeLimit() {
    if (!saved_ok) return;  // restoring a zeroed struct would set the limit to 0 bytes
    ::setrlimit(RLIMIT_FSIZE, &saved);
    std::signal(SIGXFSZ, saved_handler);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;
};

}  // namespace cotreg::test
