// test::FileSizeLimit: run a scope with the process's file-size limit (RLIMIT_FSIZE) at `bytes`,
// so a write past it fails with EFBIG as a full disk fails with ENOSPC; SIGXFSZ, which would
// kill the process, is ignored meanwhile. Restores both on exit.
//
// test::run_under_file_size_limit: runs a main-like body in a forked child whose limit is `bytes`
// and whose SIGXFSZ is at its default disposition (kill), as a shell's `ulimit -f` leaves a
// command: what the body's own code does about the signal decides whether it lives to report.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <functional>
#include <iostream>
#include <string>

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

struct ChildOutcome {
  bool exited = false;  // ended by _exit (else killed: `signal`)
  int code = -1;        // its exit code, when exited
  int signal = 0;       // the signal that killed it, when not
  std::string err;      // what it wrote to stderr (std::cerr and fd 2)
};

inline ChildOutcome run_under_file_size_limit(rlim_t bytes, const std::function<int()>& body) {
  ChildOutcome out;
  int fds[2];
  if (::pipe(fds) != 0) return out;
  std::cout.flush();
  std::cerr.flush();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    ::dup2(fds[1], STDERR_FILENO);
    std::signal(SIGXFSZ, SIG_DFL);
    struct rlimit l {};
    int rc = 99;  // the limit could not be set
    if (::getrlimit(RLIMIT_FSIZE, &l) == 0) {
      l.rlim_cur = bytes;
      if (::setrlimit(RLIMIT_FSIZE, &l) == 0) rc = body();
    }
    std::cerr.flush();
    std::fflush(nullptr);
    ::_exit(rc);
  }
  ::close(fds[1]);
  if (pid < 0) {
    ::close(fds[0]);
    return out;
  }
  char buf[4096];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;)
    out.err.append(buf, static_cast<size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  out.exited = WIFEXITED(status);
  out.code = out.exited ? WEXITSTATUS(status) : -1;
  out.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  return out;
}

}  // namespace cotreg::test
