// Corpus replay: every seed and every crash reproducer under fuzz/corpus/<parser>/ is run
// through the same entry the libFuzzer targets use. A parser may accept or throw cotreg::Error.
#include <dirent.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "fuzz/fuzz_targets.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') out.push_back(dir + "/" + e->d_name);
    ::closedir(d);
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(FuzzCorpus, EveryParserSurvivesItsCorpus) {
  int total = 0;
  for (const auto& t : fuzz::kTargets) {
    const auto files = files_in(std::string(COTREG_SOURCE_DIR) + "/fuzz/corpus/" + t.name);
    EXPECT_FALSE(files.empty()) << "no corpus for " << t.name;
    for (const auto& f : files) {
      const std::string bytes = io_read_file(f);
      EXPECT_NO_THROW(fuzz::run_one(t.fn, reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size())) << f;
      // Every prefix too: truncation must give an error, never a crash.
      for (std::size_t n = 0; n < bytes.size(); n += std::max<std::size_t>(1, bytes.size() / 64))
        EXPECT_NO_THROW(fuzz::run_one(t.fn, reinterpret_cast<const uint8_t*>(bytes.data()), n)) << f << " prefix " << n;
      ++total;
    }
  }
  EXPECT_GE(total, 17);
}

TEST(FuzzCorpus, SeedsAreValidInputs) {
  // The seeds are well-formed files: each parses without error (so the fuzzer starts from depth).
  for (const auto& t : fuzz::kTargets)
    for (const auto& f : files_in(std::string(COTREG_SOURCE_DIR) + "/fuzz/corpus/" + t.name)) {
      if (f.find("/crash-") != std::string::npos) continue;  // reproducers are expected to fail
      const std::string bytes = io_read_file(f);
      EXPECT_NO_THROW(t.fn(bytes)) << f;
    }
}

}  // namespace
}  // namespace cotreg
