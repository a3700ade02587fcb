// ablation: the paper's Table 5 (PE / OS / PM / SM on and off) on the 3DMatch / 3DLoMatch pairs.
//
// OS (overlap-score marginals vs uniform) and SM (structural matching, xi2 = 0 when off) are
// eval-time switches of CotregConfig (pipeline/model/cotreg.h): each row re-runs the learned
// registration with the switch set on the same trained weights. PE (positional encoding) changes
// the network, so its rows need a model trained with PE off (experiments/ablation/train_pe.sh
// trains a matched PE on / PE off pair; pass them with --model-pe-on / --model-pe-off).
//
// Metrics as `cotreg eval` (pipeline/metrics/metrics.h), at #Samples = 1000 as the paper's table:
// IR at 10 cm of the sampled correspondences, FMR (IR > 5 %, per scene then mean) and the
// official RR (e^2 < 0.04 over pairs with a gt.info record and j - i > 1), per benchmark.
// build/experiment_ablation (experiments/common/experiment.h): results.md, results.json,
// items.jsonl (resumable), run.json and ablation_ir.png in experiments/results/ablation/.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sys/stat.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"
#include "experiments/ablation/ablation_pair.h"
#include "experiments/ablation/ablation_table.h"
#include "experiments/ot_study/items.h"
#include "nn/checkpoint.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {
namespace {

using json = nlohmann::json;

struct AblationArgs {
  std::string data, model, out;
  std::string model_pe_on, model_pe_off;  // the matched retrained pair (train_pe.sh)
  std::string retrain_note;               // how the pair was trained (goes into the table)
  int samples = 1000;
  int limit = 0;
  uint64_t seed = 0;  // RANSAC's (--seed)
};

// "<folder>/<file>" of a model path: stable across absolute / relative spellings.
std::string model_tag(const std::string& p) {
  const std::filesystem::path f(p);
  return f.parent_path().filename().string() + "/" + f.filename().string();
}

int run(Experiment& rec, const AblationArgs& a) {
  COTREG_CHECK(a.samples >= 0, "--samples must be >= 0");
  COTREG_CHECK(!a.model.empty(), "--model: no model file (and none in models/)");
  COTREG_CHECK(a.model_pe_on.empty() == a.model_pe_off.empty(), "--model-pe-on and --model-pe-off go together");
  const Dataset ds = dataset_open(a.data + "/3dmatch");
  size_t n = ds.pairs.size();
  if (a.limit > 0) n = std::min<size_t>(n, a.limit);
  COTREG_CHECK(n > 0, a.data << "/3dmatch: no pairs");

  const std::vector<AblationRowSpec> specs = ablation_row_specs(a.model, a.model_pe_on, a.model_pe_off);

  json result = {{"model", a.model}, {"model_pe_on", a.model_pe_on}, {"model_pe_off", a.model_pe_off},
                 {"retrain_note", a.retrain_note}, {"samples", a.samples}, {"data", a.data}, {"rows", json::array()}};
  for (const AblationRowSpec& s : specs) {
    json row = {{"model_set", s.model_set}, {"model_path", s.model_path}, {"pe", s.pe}, {"os", s.os}, {"sm", s.sm},
                {"in_paper", ablation_paper_row(s.pe, s.os, s.sm) != nullptr}};
    if (s.model_path.empty()) {
      row["needs_retraining"] =
          "experiments/ablation/train_pe.sh && experiments/ablation/run.sh";
      result["rows"].push_back(row);
      continue;
    }
    CotregModel model = cotreg_model_load(s.model_path);
    ablation_apply_switches(s, &model);
    // The model's bytes, not its size, in every key: a retrain with the same config writes a
    // file of the same size, whose items a resume would have credited to the new weights.
    const std::string model_id =
        model_tag(s.model_path) + "|" + nn::fnv1a64_hex(io_read_file(s.model_path));
    for (size_t i = 0; i < n; ++i) {
      const PairEntry& e = ds.pairs[i];
      const std::string key =
          ablation_item_key(model_id, s.pe, s.os, s.sm, a.samples, e.source, e.target);
      std::fprintf(stderr, "[%s %s] pair %zu/%zu %s\n", s.model_set.c_str(),
                   ablation_switches(s.pe, s.os, s.sm).c_str(), i + 1, n,
                   ablation_pair_name(e.source, e.target).c_str());
      json r = experiment_item_or(
          rec, key, [&] { return ablation_evaluate_pair(model, e, ds, a.samples, a.seed); });
      r["scene"] = e.scene;
      r["target_id"] = e.target_id;
      r["source_id"] = e.source_id;
      r["benchmark"] = e.benchmark;
      row["pairs"].push_back(r);
    }
    const json by_benchmark = ablation_summarise_benchmarks(row["pairs"]);
    row["3DMatch"] = by_benchmark["3DMatch"];
    row["3DLoMatch"] = by_benchmark["3DLoMatch"];
    result["rows"].push_back(row);
  }
  result["run"] = {{"command", experiment_command_line(rec)}, {"commit", experiment_git_commit()}};
  const PlotSpec plot = ablation_ir_plot(result);
  if (!plot.categories.empty()) plot_write_png(plot, a.out + "/ablation_ir.png");
  const std::string md = ablation_markdown(result, a.samples, a.retrain_note) + "\n![IR per row](ablation_ir.png)\n";
  for (json& row : result["rows"]) row.erase("pairs");  // the items hold them
  experiment_write_results(rec, md, result);
  std::printf("wrote %s/results.md and results.json\n", a.out.c_str());
  return 0;
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  cotreg::AblationArgs a;
  cotreg::ExperimentDef def;
  def.name = "ablation";
  def.description = "Table 5 ablation: PE / OS / PM / SM on the 3DMatch pairs";
  def.add_options = [&](CLI::App& app) {
    app.add_option("--model-pe-on", a.model_pe_on, "matched retrained model with PE on (train_pe.sh)");
    app.add_option("--model-pe-off", a.model_pe_off, "matched retrained model with PE off (train_pe.sh)");
    app.add_option("--retrain-note", a.retrain_note, "how the matched pair was trained (printed in the table)");
    app.add_option("--samples", a.samples, "top-n correspondences (the paper's table: 1000)")->capture_default_str();
  };
  // The matched pair of train_pe.sh, when present, is used without flags (so `make experiments`
  // and run.sh produce the same rows); the note names its step counts from the training logs.
  // Its runs go to results/ablation_retrained/: the pair is not in the repository, so a clone's
  // run (the shipped model's rows only) must find results/ablation/ holding its own config.
  const std::string tmp = std::string(COTREG_SOURCE_DIR) + "/experiments/results/ablation/tmp/train_pe_";
  if (cotreg::io_is_file(tmp + "on/model.bin") && cotreg::io_is_file(tmp + "off/model.bin")) {
    def.folder = "ablation_retrained";
    a.model_pe_on = tmp + "on/model.bin";
    a.model_pe_off = tmp + "off/model.bin";
    auto steps = [](const std::string& log) {
      return cotreg::io_is_file(log) ? std::to_string(cotreg::io_split_lines(cotreg::io_read_file(log)).size() - 1) : std::string("?");
    };
    a.retrain_note = "PE on: " + steps(tmp + "on/train_log.csv") + " steps, PE off: " + steps(tmp + "off/train_log.csv") +
                     " steps, configs/cpu-small.json recipe, seed 0, 1 thread; experiments/ablation/train_pe.sh";
  }
  def.config = [&] {
    return nlohmann::json{{"samples", a.samples}, {"model_pe_on", a.model_pe_on.empty() ? "" : cotreg::model_tag(a.model_pe_on)},
                          {"model_pe_off", a.model_pe_off.empty() ? "" : cotreg::model_tag(a.model_pe_off)},
                          {"retrain_note", a.retrain_note}};
  };
  def.run = [&](cotreg::Experiment& e) {
    a.data = e.args.data_dir;
    a.model = e.args.model_path;
    a.out = e.dir;
    a.limit = e.args.limit;
    a.seed = e.args.seed;
    return cotreg::run(e, a);
  };
  return cotreg::experiment_main(argc, argv, def);
}
