// test::error_message(f): runs f() and returns the message of the cotreg::Error it throws, or ""
// when it throws none, for tests that check what an error says (the file it names, the key).
#pragma once

#include <string>
#include <utility>

#include "common/check.h"

namespace cotreg::test {

template <class F>
std::string error_message(F&& f) {
  try {
    std::forward<F>(f)();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace cotreg::test
