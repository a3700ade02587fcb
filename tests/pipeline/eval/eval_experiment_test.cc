#include "pipeline/eval/eval_experiment.h"

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "../test_util.h"
#include "common/check.h"
#include "eval_test_data.h"
#include "pipeline/io/file_util.h"
#include "tests/file_size_limit.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

// A data root holding 3dmatch/ with the real pair (0, 6) and its gt.info: what `make
// experiments` passes, to be resolved to its 3dmatch/.
std::string make_data_root(const std::string& root) {
  test::make_folder_with_gt(root + "/3dmatch");
  return root;
}

// The FPFH row only (no forward pass), RANSAC-2k on the top 1000: a few seconds.
EvalExperimentArgs small_args(const test::TempDir& dir) {
  EvalExperimentArgs a;
  a.name = "probe";
  a.data = make_data_root(dir.file("data"));
  a.model = std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1.bin";
  a.out = dir.file("out");
  return a;
}
EvalTableOptions small_options() {
  EvalTableOptions o;
  o.matchers.clear();
  o.samples = {1000};
  o.estimators = {Estimator::kRansac};
  o.ransac.max_iterations = 2000;
  o.ransac.seed = 5;
  return o;
}

size_t lines_of(const std::string& path) { return io_split_lines(io_read_file(path)).size(); }

TEST(EvalExperiment, ResolvesTheDataRootWritesItsFilesAndResumes) {
  const test::TempDir dir("eval_experiment");
  const EvalExperimentArgs a = small_args(dir);
  const EvalExperimentRun r = eval_experiment_run(a, small_options(), "probe --seed 5");
  EXPECT_EQ(r.args.data, a.data + "/3dmatch");
  ASSERT_EQ(r.records.size(), 1u);
  EXPECT_TRUE(r.records[0].error.empty()) << r.records[0].error;
  ASSERT_EQ(r.records[0].methods.size(), 1u);  // FPFH only
  EXPECT_EQ(r.meta.model_name, "cotreg-cpu-small-v1");
  EXPECT_EQ(r.meta.command, "probe --seed 5");
  for (const char* f : {"run.json", "table.json", "table.md", "pairs.jsonl"}) EXPECT_TRUE(io_is_file(a.out + "/" + f)) << f;
  const nlohmann::json run = nlohmann::json::parse(io_read_file(a.out + "/run.json"));
  EXPECT_EQ(run["experiment"], "probe");
  EXPECT_EQ(run["command"], "probe --seed 5");
  EXPECT_EQ(run["pairs"].get<int>(), 1);
  EXPECT_EQ(run["seed"].get<int>(), 5);
  EXPECT_FALSE(run["full"].get<bool>());
  // experiments/common's run.json keys (this writer had commit, dirty, machine.cpu and
  // machine.hardware_threads before session 35).
  EXPECT_TRUE(run["git_dirty"].is_boolean());
  EXPECT_EQ(run["git_commit"].get<std::string>().size(), 40u);
  EXPECT_GE(run["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(run["machine"]["cpu_model"].get<std::string>().empty());
  EXPECT_EQ(run["data_dir"], r.args.data);
  EXPECT_FALSE(run.contains("commit"));
  EXPECT_EQ(run["config"], eval_table_config(r.args.data, a.model, r.opts));
  const size_t jsonl = lines_of(a.out + "/pairs.jsonl");
  EXPECT_GE(jsonl, 1u);

  // Again without --fresh: the pair is read back, not recomputed (same pose, no new line).
  const EvalExperimentRun again = eval_experiment_run(a, small_options(), "probe --seed 5");
  ASSERT_EQ(again.records.size(), 1u);
  EXPECT_EQ(lines_of(a.out + "/pairs.jsonl"), jsonl);
  ASSERT_EQ(again.records[0].methods.size(), 1u);
  EXPECT_EQ(again.records[0].methods[0].cells.size(), r.records[0].methods[0].cells.size());
  EXPECT_EQ(nlohmann::json::parse(io_read_file(a.out + "/table.json")), eval_table_json(r.groups, r.meta, r.opts));
}

TEST(EvalExperiment, FullScaleRunsEveryRansacIteration) {
  const test::TempDir dir("eval_experiment_full");
  EvalExperimentArgs a = small_args(dir);
  a.full = true;
  a.limit = 1;
  const EvalExperimentRun r = eval_experiment_run(a, small_options(), "probe --full");
  EXPECT_EQ(r.opts.ransac.confidence, 1.0);
  EXPECT_TRUE(nlohmann::json::parse(io_read_file(a.out + "/run.json"))["full"].get<bool>());
}

// As experiments/common's: a full-scale run gets <name>_full by default, so it never resumes into
// (or is refused by) the small-scale folder (before session 35 both were results/<name>).
TEST(EvalExperiment, FullScaleRunsHaveTheirOwnResultsFolder) {
  const std::string results = std::string(COTREG_SOURCE_DIR) + "/experiments/results/";
  EXPECT_EQ(eval_experiment_default_out("samples", false), results + "samples");
  EXPECT_EQ(eval_experiment_default_out("samples", true), results + "samples_full");
}

TEST(EvalExperiment, ReportWritesResultsMdAndFailsWhenAPairFailed) {
  const test::TempDir dir("eval_experiment_report");
  EvalExperimentRun r = eval_experiment_run(small_args(dir), small_options(), "probe");
  EXPECT_EQ(eval_experiment_report(r, "Probe title", "![fig](fig.png)\n", kEvalTable1), 0);
  const std::string md = io_read_file(r.args.out + "/results.md");
  EXPECT_EQ(md.rfind("# Probe title\n\nRegenerate: `probe`", 0), 0u) << md.substr(0, 200);
  EXPECT_NE(md.find("![fig](fig.png)"), std::string::npos);
  EXPECT_NE(md.find("\n## COTReg evaluation tables"), std::string::npos);  // its title one level down
  EXPECT_NE(md.find("### Table 1"), std::string::npos);
  EXPECT_EQ(md.find("Table 2"), std::string::npos);
  r.records[0].error = "cannot read the source";
  EXPECT_EQ(eval_experiment_report(r, "Probe title", "", kEvalTable1), 1);
}

TEST(EvalExperiment, MainReturnsTheBodysCodeAndOneOnAnError) {
  EXPECT_EQ(eval_experiment_main("probe", [] { return 7; }), 7);
  EXPECT_EQ(eval_experiment_main("probe", []() -> int { throw Error("bad input"); }), 1);
  const test::TempDir dir("eval_experiment_bad");
  EvalExperimentArgs a = small_args(dir);
  a.threads = -1;
  EXPECT_THROW(eval_experiment_run(a, small_options(), "probe"), Error);
  a.threads = 0;
  a.name.clear();
  EXPECT_THROW(eval_experiment_run(a, small_options(), "probe"), Error);
}

// experiment_samples / experiment_estimators under `ulimit -f` (SIGXFSZ at its default, which
// kills): a write past the limit is an error naming the file, exit 1, no temporary left, because
// eval_experiment_main ignores the signal. Before session 35 the child was killed by SIGXFSZ.
TEST(EvalExperiment, AWritePastTheFileSizeLimitIsAnErrorNotAKill) {
  const test::TempDir dir("eval_experiment_fsize");
  std::filesystem::create_directories(dir.path);
  const std::string path = dir.file("big.json");
  const test::ChildOutcome c = test::run_under_file_size_limit(100, [&] {
    return eval_experiment_main("probe", [&] {
      io_write_file_atomic(path, std::string(1000, 'x'));
      return 0;
    });
  });
  EXPECT_TRUE(c.exited) << "killed by signal " << c.signal;
  EXPECT_EQ(c.code, 1) << c.err;
  EXPECT_NE(c.err.find("probe: error: " + path + ": write failed (" + std::strerror(EFBIG) + ")"),
            std::string::npos)
      << c.err;
  for (const auto& f : std::filesystem::directory_iterator(dir.path))
    EXPECT_EQ(f.path().filename().string().find(".tmp."), std::string::npos) << f.path();
}

}  // namespace
}  // namespace cotreg
