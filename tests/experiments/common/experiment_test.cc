#include "experiments/common/experiment.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/check.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  std::string path = "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_experiment";
  TempDir() { fs::remove_all(path); }
  ~TempDir() { fs::remove_all(path); }
};

// Runs a toy experiment over items a, b, c; `computed` counts the items it actually computes.
int run_toy(const std::string& out, int* computed, const std::string& setting, std::vector<std::string> extra = {},
            const std::string& data = COTREG_DATA_DIR) {
  ExperimentDef def;
  def.name = "toy";
  def.config = [&] { return nlohmann::json{{"setting", setting}}; };
  def.run = [&](Experiment& e) {
    e.total = 3;
    for (const std::string key : {"a", "b", "c"}) {
      if (experiment_done(e, key)) continue;
      experiment_progress(e, key);
      ++*computed;
      experiment_append(e, key, {{"value", static_cast<int>(key[0])}});
    }
    int sum = 0;
    for (const auto& j : e.items) sum += j["value"].get<int>();
    experiment_write_results(e, md_table({"sum"}, {{std::to_string(sum)}}), {{"sum", sum}});
    return 0;
  };
  std::vector<std::string> args = {"experiment_toy", "--out", out, "--data", data, "--seed", "7"};
  args.insert(args.end(), extra.begin(), extra.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return experiment_main(static_cast<int>(argv.size()), argv.data(), def);
}

TEST(Experiment, WritesResultsRunFactsAndItems) {
  TempDir d;
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  EXPECT_EQ(computed, 3);
  const nlohmann::json run = nlohmann::json::parse(io_read_file(d.path + "/run.json"));
  EXPECT_NE(run["command"].get<std::string>().find("--seed 7"), std::string::npos);
  EXPECT_EQ(run["seed"], 7);
  EXPECT_EQ(run["config"]["setting"], "x");
  EXPECT_GE(run["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(run["machine"]["cpu_model"].get<std::string>().empty());
  EXPECT_EQ(run["git_commit"].get<std::string>().size(), 40u);  // the tests run inside the repository
  const nlohmann::json res = nlohmann::json::parse(io_read_file(d.path + "/results.json"));
  EXPECT_EQ(res["summary"]["sum"], 'a' + 'b' + 'c');
  EXPECT_EQ(res["items"].size(), 3u);
  const std::string md = io_read_file(d.path + "/results.md");
  EXPECT_NE(md.find("| sum |"), std::string::npos);
  EXPECT_NE(md.find("Command: `"), std::string::npos);
}

TEST(Experiment, ResumesWithoutRedoingFinishedItems) {
  TempDir d;
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  // Simulate a run killed after item "a": keep its line plus a torn half line.
  const std::string items = d.path + "/items.jsonl";
  const std::string first = io_read_file(items).substr(0, io_read_file(items).find('\n') + 1);
  io_write_file_atomic(items, first + "{\"key\": \"b\", \"val");
  computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  EXPECT_EQ(computed, 2);  // b and c only
  const nlohmann::json res = nlohmann::json::parse(io_read_file(d.path + "/results.json"));
  EXPECT_EQ(res["summary"]["sum"], 'a' + 'b' + 'c');
  EXPECT_NE(io_read_file(d.path + "/results.md").find("resumed 1 of 3 items"), std::string::npos);
  computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  EXPECT_EQ(computed, 0);  // everything finished
}

TEST(Experiment, RefusesToMixItemsOfAnotherConfigUnlessFresh) {
  TempDir d;
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "y"), kExitError);
  EXPECT_EQ(computed, 0);
  EXPECT_EQ(run_toy(d.path, &computed, "y", {"--fresh"}), 0);
  EXPECT_EQ(computed, 3);
}

TEST(Experiment, BadFlagsAndMissingDataFail) {
  TempDir d;
  int computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--no-such-flag"}), kExitUsage);
  EXPECT_EQ(run_toy(d.path, &computed, "x", {}, "/nonexistent_cotreg_data"), kExitError);
  EXPECT_EQ(computed, 0);
}

TEST(Experiment, AppendRejectsADuplicateKey) {
  TempDir d;
  fs::create_directories(d.path);
  Experiment e;
  e.name = "dup";
  e.dir = d.path;
  experiment_append(e, "k", {{"v", 1}});
  EXPECT_TRUE(experiment_done(e, "k"));
  EXPECT_EQ(experiment_item(e, "k")["v"], 1);
  EXPECT_THROW(experiment_append(e, "k", {{"v", 2}}), Error);
  EXPECT_THROW(experiment_item(e, "nope"), Error);
}

TEST(Experiment, FormattingHelpers) {
  EXPECT_EQ(fmt(1.23456, 2), "1.23");
  EXPECT_EQ(fmt(NAN, 2), "-");
  EXPECT_EQ(md_table({"a", "b"}, {{"1", "2"}}), "| a | b |\n|---|---|\n| 1 | 2 |\n");
  EXPECT_THROW(md_table({"a", "b"}, {{"1"}}), Error);
}

}  // namespace
}  // namespace cotreg
