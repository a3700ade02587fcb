// scripts/mutations.json (the entries of scripts/mutation_sweep.py) against the sources: every
// entry's text occurs exactly once in its file, and its target is a test binary (or the entry
// names ctest tests). A refactor that moves such a text fails here, in CI, instead of making the
// next hour-long sweep report STALE.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

size_t occurrences(const std::string& text, const std::string& piece) {
  size_t n = 0;
  for (size_t at = text.find(piece); at != std::string::npos; at = text.find(piece, at + 1)) ++n;
  return n;
}

TEST(Mutations, EveryEntryNamesTextFoundOnceInItsFileAndAUniqueName) {
  const std::string root = COTREG_SOURCE_DIR;
  for (const char* list : {"scripts/mutations.json", "scripts/mutations_not_kept.json"}) {
    const nlohmann::json entries = nlohmann::json::parse(io_read_file(root + "/" + list));
    ASSERT_TRUE(entries.is_array()) << list;
    EXPECT_GT(entries.size(), 0u) << list;
    std::set<std::string> names;
    for (const auto& e : entries) {
      const std::string name = e.at("name"), file = e.at("file"), old = e.at("old"), target = e.at("target");
      EXPECT_TRUE(names.insert(name).second) << list << ": two entries named '" << name << "'";
      EXPECT_FALSE(old.empty()) << name;
      EXPECT_NE(old, e.at("new").get<std::string>()) << name;
      EXPECT_EQ(occurrences(io_read_file(root + "/" + file), old), 1u) << list << ": '" << name << "' in " << file;
      // A gtest binary, or (entries with "ctest": a regex of ctest test names) what those tests run.
      if (e.contains("ctest"))
        EXPECT_FALSE(e.at("ctest").get<std::string>().empty()) << name;
      else
        EXPECT_NE(target.find("_tests"), std::string::npos) << name << ": target " << target;
    }
  }
}

}  // namespace
}  // namespace cotreg
