// Two error tiers (see docs/decisions.md, "Errors"):
//  - COTREG_CHECK(cond, msg): a programmer error or a violated precondition of an API
//    (wrong shape, non-contiguous tensor, invalid options). Throws cotreg::Error with
//    file:line and the message, so tests can expect it and the CLI can report it.
//  - Errors caused by the data (malformed file, NaN in a scan, RANSAC found nothing) throw
//    cotreg::Error naming the file/problem, or set a status in the result struct where
//    "no answer" is an honest outcome.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace cotreg {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

namespace detail {
[[noreturn]] inline void check_failed(const char* file, int line, const char* cond,
                                      const std::string& msg) {
  std::ostringstream os;
  os << msg << " [" << cond << " failed at " << file << ":" << line << "]";
  throw Error(os.str());
}
}  // namespace detail

// Returns f(); a cotreg::Error thrown by it is rethrown as "<context>: <its message>" (e.g. which
// of two clouds a shared routine failed on).
template <typename F>
decltype(auto) with_context(const std::string& context, F&& f) {
  try {
    return f();
  } catch (const Error& e) {
    throw Error(context + ": " + e.what());
  }
}

}  // namespace cotreg

// Usage: COTREG_CHECK(x.rows() == y.rows(), "cdist: row mismatch " << x.rows() << " vs " << y.rows());
#define COTREG_CHECK(cond, msg_stream)                                                       \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      std::ostringstream cotreg_check_os_;                                                    \
      cotreg_check_os_ << msg_stream;                                                         \
      ::cotreg::detail::check_failed(__FILE__, __LINE__, #cond, cotreg_check_os_.str());     \
    }                                                                                         \
  } while (0)
