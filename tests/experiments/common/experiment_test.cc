#include "experiments/common/experiment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/check.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/model/rotation_search.h"
#include "tests/error_message.h"
#include "tests/file_size_limit.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

using test::TempDir;

// Runs a toy experiment over items `keys` (a, b, c), summing their values as its table;
// `computed` counts the items it actually computes. The keys are not in the config: as the pairs
// of a data folder, they may change between runs.
int run_toy(const std::string& out, int* computed, const std::string& setting,
            std::vector<std::string> extra = {}, const std::string& data = COTREG_DATA_DIR,
            const std::string& seed = "7", const std::vector<std::string>& keys = {"a", "b", "c"}) {
  ExperimentDef def;
  def.name = "toy";
  def.config = [&] { return nlohmann::json{{"setting", setting}}; };
  def.run = [&](Experiment& e) {
    e.total = static_cast<int>(keys.size());
    for (const std::string& key : keys) {
      if (experiment_done(e, key)) {
        experiment_item(e, key);
        continue;
      }
      experiment_progress(e, key);
      ++*computed;
      experiment_append(e, key, {{"value", static_cast<int>(key[0])}});
    }
    // The run holds its folder: another command could not start in it now.
    if (test::error_message([&] { io_lock_folder(e.dir, "a probe"); }).find("in use by another cotreg process") ==
        std::string::npos)
      ADD_FAILURE() << e.dir << " is not locked while the experiment runs";
    int sum = 0;
    for (const auto& j : experiment_run_items(e)) sum += j["value"].get<int>();
    experiment_write_results(e, md_table({"sum"}, {{std::to_string(sum)}}), {{"sum", sum}});
    return 0;
  };
  std::vector<std::string> args = {"experiment_toy", "--out", out, "--data", data, "--seed", seed};
  args.insert(args.end(), extra.begin(), extra.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return experiment_main(static_cast<int>(argv.size()), argv.data(), def);
}

// An Experiment writing into d, without the CLI: for the helpers' own tests.
Experiment experiment_in(const TempDir& d, const std::string& name) {
  fs::create_directories(d.path);
  Experiment e;
  e.name = name;
  e.dir = d.path;
  return e;
}

TEST(Experiment, WritesResultsRunFactsAndItems) {
  TempDir d("experiment");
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
  TempDir d("experiment");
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
  // While another run holds the folder, a second one fails before it computes anything.
  const FolderLock other = io_lock_folder(d.path, "another toy run");
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--fresh"}), kExitError);
  EXPECT_EQ(computed, 0);
  EXPECT_TRUE(io_is_file(items));  // --fresh did not get to drop the items
}

// The tables are made of the items this run asked for: a key no longer asked for (a pair gone
// from the data folder) stays in items.jsonl for a later run but leaves the table, and a second
// line of a key (a copied file) is dropped rather than counted twice.
TEST(Experiment, TablesHoldThisRunsItemsOnceEach) {
  TempDir d("experiment_run_items");
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x", {}, COTREG_DATA_DIR, "7", {"a", "c"}), 0);
  EXPECT_EQ(computed, 0);
  nlohmann::json res = nlohmann::json::parse(io_read_file(d.path + "/results.json"));
  EXPECT_EQ(res["summary"]["sum"], 'a' + 'c');
  ASSERT_EQ(res["items"].size(), 2u);
  EXPECT_EQ(res["items"][1]["key"], "c");
  const std::string md = io_read_file(d.path + "/results.md");
  EXPECT_NE(md.find("resumed 2 of 2 items"), std::string::npos) << md;
  EXPECT_NE(md.find("also holds 1 items this invocation did not ask for"), std::string::npos) << md;
  const std::string items = d.path + "/items.jsonl";
  const std::string text = io_read_file(items);
  io_write_file_atomic(items, text + text.substr(0, text.find('\n') + 1));  // "a" twice
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  EXPECT_EQ(computed, 0);
  res = nlohmann::json::parse(io_read_file(d.path + "/results.json"));
  EXPECT_EQ(res["summary"]["sum"], 'a' + 'b' + 'c');
  EXPECT_EQ(res["items"].size(), 3u);
  EXPECT_EQ(io_read_file(items), text);  // the second line is gone from the file too
}

// Items whose run.json cannot say which config computed them (torn, no "config", missing) are
// refused rather than relabelled with this run's config; --fresh starts over.
TEST(Experiment, ItemsBesideAnUnreadableRunJsonAreRefused) {
  TempDir d("experiment_bad_run_json");
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  const std::string run = d.path + "/run.json";
  const std::string good = io_read_file(run);
  for (const std::string& bad :
       {good.substr(0, 40), std::string("{\"experiment\": \"toy\"}"), std::string()}) {
    if (bad.empty())
      fs::remove(run);
    else
      io_write_file_atomic(run, bad);
    computed = 0;
    std::string err;
    {
      testing::internal::CaptureStderr();
      EXPECT_EQ(run_toy(d.path, &computed, "y"), kExitError) << bad;
      err = testing::internal::GetCapturedStderr();
    }
    EXPECT_EQ(computed, 0);
    EXPECT_NE(err.find("which config computed them cannot be checked"), std::string::npos) << err;
  }
  EXPECT_EQ(run_toy(d.path, &computed, "y", {"--fresh"}), 0);
  EXPECT_EQ(computed, 3);
}

TEST(Experiment, RefusesToMixItemsOfAnotherConfigUnlessFresh) {
  TempDir d("experiment");
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x"), 0);
  computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "y"), kExitError);
  EXPECT_EQ(computed, 0);
  EXPECT_EQ(run_toy(d.path, &computed, "y", {"--fresh"}), 0);
  EXPECT_EQ(computed, 3);
  // The seed is part of the config: another seed is another run.
  computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "y", {}, COTREG_DATA_DIR, "8"), kExitError);
  EXPECT_EQ(computed, 0);
}

// The model's bytes and the data folder are part of the config: every trained run writes a
// model.bin, so another model of that name (or the same file retrained) resumed the first one's
// items and credited them to it; so did another --data folder. A run.json from before either was
// recorded is resumed on the rest of its config.
TEST(Experiment, ResumeChecksTheModelsBytesAndTheDataFolder) {
  TempDir d("experiment_inputs");
  const TempDir models("experiment_models");
  fs::create_directories(models.file("a"));
  fs::create_directories(models.file("b"));
  io_write_file_atomic(models.file("a/model.bin"), "weights A");
  io_write_file_atomic(models.file("b/model.bin"), "weights B");
  int computed = 0;
  ASSERT_EQ(run_toy(d.path, &computed, "x", {"--model", models.file("a/model.bin")}), 0);
  computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--model", models.file("b/model.bin")}), kExitError);
  EXPECT_EQ(computed, 0);
  const std::string other_data = models.path;  // any folder other than the first run's
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--model", models.file("a/model.bin")}, other_data),
            kExitError);
  EXPECT_EQ(computed, 0);
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--model", models.file("a/model.bin")}), 0);
  EXPECT_EQ(computed, 0);  // the same inputs resume
  // A run.json written before the digest and the data were recorded.
  nlohmann::json run = nlohmann::json::parse(io_read_file(d.path + "/run.json"));
  run["config"].erase("model_fnv1a");
  run["config"].erase("data");
  io_write_file_atomic(d.path + "/run.json", run.dump());
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--model", models.file("b/model.bin")}), 0);
  EXPECT_EQ(computed, 0);
  EXPECT_TRUE(
      nlohmann::json::parse(io_read_file(d.path + "/run.json"))["config"].contains("model_fnv1a"));
}

TEST(Experiment, FullScaleRunsHaveTheirOwnResultsFolder) {
  ExperimentDef def;
  def.name = "samples";
  const std::string results = std::string(COTREG_SOURCE_DIR) + "/experiments/results/";
  EXPECT_EQ(experiment_default_out_dir(def, false), results + "samples");
  EXPECT_EQ(experiment_default_out_dir(def, true), results + "samples_full");
  def.folder = "ablation_retrained";
  EXPECT_EQ(experiment_default_out_dir(def, true), results + "ablation_retrained_full");
}

// The rows' RANSAC seed is the experiment's --seed, for FPFH and for the learned path.
TEST(Experiment, MethodsTakeTheRansacSeed) {
  EXPECT_EQ(method_fpfh("f", 0.05, 9).reg.opts.ransac.seed, 9u);
  const Method m = method_learned("m", std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin", 1000, 0.05, 0, 9);
  EXPECT_EQ(m.reg.learned.ransac.seed, 9u);
  EXPECT_EQ(m.reg.learned.num_samples, 1000);
}

// data_voxel scales the clouds so the model's first voxel sees it, and every RANSAC distance with
// them (the final one and a rotation search's selection), so inliers stay 30 cm of the data.
TEST(Experiment, LearnedMethodsScaleCloudsAndEveryRansacDistanceToTheDataVoxel) {
  const std::string model = std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin";
  const Method m = method_learned("m", model, 0, 0.30, 0.30, 0, "plane");
  const double first = m.reg.model->config.backbone.pyramid.first_voxel;
  EXPECT_NEAR(m.reg.scale, first / 0.30, 1e-12);
  EXPECT_NEAR(m.reg.learned.ransac.max_correspondence_distance, 0.30 * first / 0.30, 1e-12);
  EXPECT_NEAR(m.reg.learned.rotation_search.ransac.max_correspondence_distance, first, 1e-12);
  const Method plain = method_learned("m", model, 0, 0.05, 0, 0);
  EXPECT_EQ(plain.reg.scale, 1.0);
  EXPECT_NEAR(plain.reg.learned.ransac.max_correspondence_distance, 0.05, 1e-12);
  EXPECT_THROW(method_learned("m", model, 0, 0.05, -1, 0), Error);
}

// The experiments run the paper's one-pass protocol: a model file's stored rotation search (the
// CLI's default) is not used.
TEST(Experiment, LearnedMethodsRunOnePassWhateverTheModelFileStores) {
  const Method m = method_learned("m", std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin", 0, 0.05, 0, 0);
  ASSERT_NE(m.reg.model, nullptr);
  EXPECT_EQ(m.reg.model->config.rotation_search, "plane");
  EXPECT_EQ(m.reg.learned.rotation_search.group, RotationGroup::kNone);
  EXPECT_FALSE(m.reg.rotation_search_from_model);
  EXPECT_EQ(experiment_rotation_search_suffix("none"), "");
  // A search is run only when asked for, and the row's name says so.
  const Method p = method_learned("m", std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1.bin", 0, 0.05, 0, 0, "t12");
  EXPECT_EQ(p.reg.learned.rotation_search.group, RotationGroup::kTetrahedral);
  EXPECT_EQ(experiment_rotation_search_suffix("plane"), " + plane rotation search");
  EXPECT_THROW(method_learned("m", std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1.bin", 0, 0.05, 0, 0, ""), Error);
}

TEST(Experiment, BadFlagsAndMissingDataFail) {
  TempDir d("experiment");
  int computed = 0;
  EXPECT_EQ(run_toy(d.path, &computed, "x", {"--no-such-flag"}), kExitUsage);
  EXPECT_EQ(run_toy(d.path, &computed, "x", {}, "/nonexistent_cotreg_data"), kExitError);
  EXPECT_EQ(computed, 0);
}

TEST(Experiment, AppendRejectsADuplicateKey) {
  TempDir d("experiment");
  Experiment e = experiment_in(d, "dup");
  experiment_append(e, "k", {{"v", 1}});
  EXPECT_TRUE(experiment_done(e, "k"));
  EXPECT_EQ(experiment_item(e, "k")["v"], 1);
  EXPECT_THROW(experiment_append(e, "k", {{"v", 2}}), Error);
  EXPECT_THROW(experiment_item(e, "nope"), Error);
}

// An item that cannot be appended (the disk fills: here the file-size limit) is an error naming
// the item, the file and the cause, and is not counted as done; the items before it stay, and the
// torn line is dropped when the run resumes.
TEST(Experiment, AnItemThatCannotBeWrittenIsAnErrorAndNotDone) {
  TempDir d("experiment");
  Experiment e = experiment_in(d, "full");
  experiment_append(e, "a", {{"v", 1}});
  const std::string before = io_read_file(experiment_path(e, "items.jsonl"));
  std::string error;
  {
    const test::FileSizeLimit limit(before.size() + 10);
    ASSERT_TRUE(limit.ok);
    error = test::error_message([&] { experiment_append(e, "b", {{"v", std::string(1000, 'x')}}); });
  }
  EXPECT_NE(error.find("item 'b' to " + experiment_path(e, "items.jsonl") + " (" + std::strerror(EFBIG) + ")"),
            std::string::npos) << error;
  EXPECT_FALSE(experiment_done(e, "b"));
  ASSERT_EQ(e.items.size(), 1u);
  // What reached the file is item a's line and a torn start of b's, which a resume drops
  // (Experiment.ResumesWithoutRedoingFinishedItems).
  EXPECT_EQ(io_read_file(experiment_path(e, "items.jsonl")).substr(0, before.size()), before);
  EXPECT_EQ(io_read_file(experiment_path(e, "items.jsonl")).size(), before.size() + 10);
}

// Under `ulimit -f` (SIGXFSZ at its default, which kills) an experiment's write past the limit is
// an error naming the file and the cause, exit 1, no temporary left: experiment_main ignores the
// signal. Before session 35 the child was killed by SIGXFSZ (exit status 153 in a shell).
TEST(Experiment, AWritePastTheFileSizeLimitIsAnErrorNotAKill) {
  TempDir d("experiment_fsize");
  int computed = 0;
  const test::ChildOutcome c =
      test::run_under_file_size_limit(200, [&] { return run_toy(d.path, &computed, "x"); });
  EXPECT_TRUE(c.exited) << "killed by signal " << c.signal;
  EXPECT_EQ(c.code, kExitError) << c.err;
  EXPECT_NE(c.err.find(d.path + "/run.json: write failed (" + std::strerror(EFBIG) + ")"),
            std::string::npos)
      << c.err;
  for (const auto& f : fs::directory_iterator(d.path))
    EXPECT_EQ(f.path().filename().string().find(".tmp."), std::string::npos) << f.path();
}

// The recall rows of the paper's tables: successes / pairs per (group, method), errors averaged
// over the successes only (NaN without one, null in JSON), time over all pairs, an "all pairs"
// group on request, rows sorted by (group, method).
TEST(Experiment, RecallAveragesErrorsOverTheSuccessesOnly) {
  const auto item = [](const std::string& g, const std::string& m, bool ok, double rre, double rte, double t) {
    return nlohmann::json{{"seq", g}, {"method", m}, {"success", ok}, {"rre_deg", rre}, {"rte_m", rte}, {"t_total_s", t}};
  };
  const std::vector<nlohmann::json> items = {item("00", "A", true, 1.0, 0.1, 1.0), item("00", "A", false, 90, 5, 3.0),
                                             item("00", "A", true, 3.0, 0.3, 2.0), item("08", "A", false, 45, 2, 1.0),
                                             item("00", "B", false, 10, 1, 0.5)};
  const std::vector<RecallRow> rows = experiment_recall(items, "seq", true);
  ASSERT_EQ(rows.size(), 5u);  // (00, A), (00, B), (08, A), (all pairs, A), (all pairs, B)
  const RecallRow& a00 = rows[0];
  EXPECT_EQ(a00.group, "00");
  EXPECT_EQ(a00.method, "A");
  EXPECT_EQ(a00.pairs, 3);
  EXPECT_EQ(a00.successes, 2);
  EXPECT_NEAR(a00.rr_percent, 200.0 / 3, 1e-12);
  EXPECT_DOUBLE_EQ(a00.mean_rre_deg, 2.0);  // (1 + 3) / 2: the failure's 90 deg is not averaged
  EXPECT_DOUBLE_EQ(a00.mean_rte_m, 0.2);
  EXPECT_DOUBLE_EQ(a00.mean_time_s, 2.0);   // over all three pairs
  EXPECT_EQ(rows[1].method, "B");
  EXPECT_TRUE(std::isnan(rows[1].mean_rre_deg));
  EXPECT_EQ(rows[2].group, "08");
  EXPECT_EQ(rows[3].group, "all pairs");
  EXPECT_EQ(rows[3].pairs, 4);
  EXPECT_EQ(rows[3].successes, 2);
  const nlohmann::json j = experiment_recall_json(rows);
  EXPECT_TRUE(j[1]["mean_rre_deg_successes"].is_null());
  EXPECT_DOUBLE_EQ(j[0]["mean_rre_deg_successes"].get<double>(), 2.0);
}

// A method's scale (LiDAR fed to an indoor model at its density) is undone in what is reported:
// FPFH + RANSAC on the real pair 6 -> 0 with the clouds and the voxel doubled gives the pose of
// the unscaled run (a factor of 2 is exact in floating point, so up to rounding of t / 2), and
// experiment_register_pairs appends one item per (method, pair), loading the pair once, and
// does nothing on a second call.
TEST(Experiment, RegistersPairsAndUndoesAMethodsScale) {
  TempDir d("experiment");
  Experiment e = experiment_in(d, "reg");
  const std::string frag = std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/";
  const PointCloud src = cloud_read(frag + "cloud_bin_6.ds025.ply"), tgt = cloud_read(frag + "cloud_bin_0.ds025.ply");
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  int loads = 0;
  ExperimentPair pair{"6-0", [&](PointCloud* s, PointCloud* t) { *s = src, *t = tgt, ++loads; }, ds.pairs.at(0).T,
                      {{"benchmark", "3DMatch"}}};
  Method plain = method_fpfh("plain", 0.05, 0), doubled = method_fpfh("doubled", 0.10, 0);
  doubled.reg.scale = 2.0;
  const auto ok = [](double rre, double rte) { return rre < 15 && rte < 0.3; };
  experiment_register_pairs(e, {pair}, {plain, doubled}, ok);
  EXPECT_EQ(loads, 1);
  const nlohmann::json a = experiment_item(e, "plain|6-0"), b = experiment_item(e, "doubled|6-0");
  EXPECT_TRUE(a["success"].get<bool>()) << a.dump();
  EXPECT_EQ(b["benchmark"], "3DMatch");
  for (int k = 0; k < 16; ++k) EXPECT_NEAR(a["T"][k].get<double>(), b["T"][k].get<double>(), 1e-9) << k;
  EXPECT_NEAR(a["rte_m"].get<double>(), b["rte_m"].get<double>(), 1e-9);
  // The correspondences are scaled back too: the same inlier ratio at 10 cm.
  EXPECT_GT(a["inlier_ratio_10cm"].get<double>(), 0.05);
  EXPECT_NEAR(a["inlier_ratio_10cm"].get<double>(), b["inlier_ratio_10cm"].get<double>(), 1e-9);
  experiment_register_pairs(e, {pair}, {plain, doubled}, ok);
  EXPECT_EQ(loads, 1);  // both items done: nothing read or registered again
  EXPECT_EQ(e.items.size(), 2u);
  // "success" is the experiment's rule on the errors, not "a pose was found".
  TempDir d2("experiment_strict");
  Experiment strict = experiment_in(d2, "strict");
  experiment_register_pairs(strict, {pair}, {plain}, [](double, double) { return false; });
  const nlohmann::json c = experiment_item(strict, "plain|6-0");
  EXPECT_TRUE(c["ok"].get<bool>());
  EXPECT_FALSE(c["success"].get<bool>());
  // ... and no pose is no success, however close the identity left in T is to the truth.
  TempDir d3("experiment_no_pose");
  Experiment none = experiment_in(d3, "none");
  ExperimentPair tiny{"tiny",
                      [&](PointCloud* s, PointCloud* t) {
                        s->points = src.points.topRows(3);
                        *t = *s;
                      },
                      Eigen::Matrix4d::Identity(),
                      {}};
  const std::vector<nlohmann::json> got =
      experiment_register_pairs(none, {tiny}, {plain}, [](double, double) { return true; });
  ASSERT_EQ(got.size(), 1u);
  EXPECT_FALSE(got[0]["ok"].get<bool>()) << got[0].dump();
  EXPECT_FALSE(got[0]["success"].get<bool>());
  // The returned items are this call's, resumed or new, in (pair, method) order.
  const std::vector<nlohmann::json> both =
      experiment_register_pairs(e, {pair}, {doubled, plain}, ok);
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0]["key"], "doubled|6-0");
  EXPECT_EQ(both[1]["key"], "plain|6-0");
}

TEST(Experiment, FormattingHelpers) {
  EXPECT_EQ(fmt(1.23456, 2), "1.23");
  EXPECT_EQ(fmt(NAN, 2), "-");
  EXPECT_EQ(md_table({"a", "b"}, {{"1", "2"}}), "| a | b |\n|---|---|\n| 1 | 2 |\n");
  EXPECT_THROW(md_table({"a", "b"}, {{"1"}}), Error);
}

// `make experiments` resumes into the committed experiments/results/ folders, and a folder whose
// run.json holds another config is refused. So the committed small-scale results must be runs
// of the default model: shipping a new model means re-running them (`--fresh`), else every
// experiment of `make experiments` stops with "a run with another config" (as after session 18,
// found in session 25). Full-scale folders (`--full`, never run by `make experiments`) and the
// ablation's retrained-pair folder are exempt.
TEST(ExperimentResults, CommittedSmallScaleResultsAreRunsOfTheDefaultModel) {
  const std::string model = fs::path(experiment_default_model()).filename().string();
  ASSERT_FALSE(model.empty());
  int checked = 0;
  for (const auto& ent : fs::directory_iterator(fs::path(COTREG_SOURCE_DIR) / "experiments" / "results")) {
    const fs::path run = ent.path() / "run.json";
    if (!ent.is_directory() || !fs::exists(run)) continue;
    const nlohmann::json j = nlohmann::json::parse(io_read_file(run.string()));
    if (j.value("full", false)) continue;
    ASSERT_TRUE(j.contains("config") && j["config"].contains("model")) << run;
    // The ablation's runs with its retrained PE pair (experiments/ablation/train_pe.sh, models not
    // in the repository) go to their own folder, which a clone's `make experiments` never opens.
    if (!j["config"].value("model_pe_on", std::string()).empty()) continue;
    std::string binary = "experiment_" + j.value("experiment", std::string("?"));
    std::replace(binary.begin(), binary.end(), '-', '_');  // ot-study -> experiment_ot_study
    EXPECT_EQ(fs::path(j["config"]["model"].get<std::string>()).filename().string(), model)
        << run << ": re-run it with the default model (`build/" << binary << " --fresh --threads 1`)";
    // The paper's one-pass protocol: no rotation search in the config (present only when one ran).
    EXPECT_FALSE(j["config"].contains("rotation_search")) << run << ": committed results are one-pass runs";
    ++checked;
  }
  EXPECT_GE(checked, 6);  // samples, estimators, cross_source, lidar, ablation, ot-study
}

}  // namespace
}  // namespace cotreg
