// How much memory this process may use: the physical memory, or less under a cgroup limit
// (containers, Slurm jobs). Used to refuse work that cannot fit before it starts.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

namespace cotreg {

// Bytes in a cgroup memory-limit file's text: v2 `memory.max` holds "max" or a byte count, v1
// `memory.limit_in_bytes` a byte count (about 2^63 when unlimited). +inf for "max", an empty or
// unparsable text, or 0.
inline double memory_limit_parse(const std::string& text) {
  const char* s = text.c_str();
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || v <= 0) return std::numeric_limits<double>::infinity();
  for (; *end; ++end)
    if (*end != '\n' && *end != ' ') return std::numeric_limits<double>::infinity();
  return v;
}

// min(physical memory, the cgroup v2 or v1 limit of this process's cgroup root when readable),
// read now (memory_available_bytes: read once per process).
inline double memory_read_available_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  double bytes = pages > 0 && page > 0 ? double(pages) * double(page) : std::numeric_limits<double>::infinity();
  for (const char* path : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(path);
    if (!in) continue;
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const double limit = memory_limit_parse(text);
    if (limit < bytes) bytes = limit;
  }
  return bytes;
}

// memory_read_available_bytes() of the first call: solvers check it on every call (the fine
// level's thousands of small OT problems), so the files are read once.
inline double memory_available_bytes() {
  static const double bytes = memory_read_available_bytes();
  return bytes;
}

}  // namespace cotreg
