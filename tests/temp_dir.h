// test::TempDir: a directory under /tmp unique to this process and a tag, created empty and
// removed with everything in it when the object goes out of scope (also when an ASSERT_* ends
// the test early), so the suite leaves nothing behind in /tmp.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

namespace cotreg::test {

struct TempDir {
  std::string path;
  explicit TempDir(const std::string& tag)
      : path("/tmp/cotreg_test_" + std::to_string(::getpid()) + "_" + tag) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;  // never throw from a destructor; a leftover is harmless
    std::filesystem::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return path + "/" + name; }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace cotreg::test
