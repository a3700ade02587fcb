// What every cotreg main() does first (build/cotreg, the experiments, the tools): SIGXFSZ ignored.
//
// A write past the file-size limit (`ulimit -f`, RLIMIT_FSIZE) raises SIGXFSZ, whose default
// action kills the process: no message, exit status 153, and an atomic write's NAME.tmp.PID left
// behind. Ignored, the write fails with EFBIG instead and the writer's error path runs: it names
// the file and the cause, removes its temporary, and the command exits 1 (docs/cli.md, "Exit
// codes"), as for a full disk (ENOSPC).
#pragma once

#include <csignal>

namespace cotreg {

inline void ignore_file_size_signal() { std::signal(SIGXFSZ, SIG_IGN); }

}  // namespace cotreg
