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
#include "experiments/ot_study/items.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"
#include "pipeline/registration/matching.h"

namespace cotreg {
namespace {

using json = nlohmann::json;

struct AblationArgs {
  std::string data, model, out;
  std::string model_pe_on, model_pe_off;  // the matched retrained pair (train_pe.sh)
  std::string retrain_note;               // how the pair was trained (goes into the table)
  int samples = 1000;
  int limit = 0;
};

// Table 5 of the paper: PE, OS, SM (PM is always on), then 3DMatch RR / FMR / IR and 3DLoMatch
// RR / FMR / IR in percent.
struct PaperRow {
  bool pe, os, sm;
  double m_rr, m_fmr, m_ir, lo_rr, lo_fmr, lo_ir;
};
constexpr PaperRow kPaperTable5[] = {
    {true, true, true, 92.9, 98.5, 86.1, 79.7, 89.7, 55.1},   {true, true, false, 91.8, 98.0, 75.9, 74.6, 88.9, 46.4},
    {false, true, true, 90.9, 97.8, 68.3, 67.2, 85.6, 35.4},  {false, true, false, 90.2, 97.6, 63.4, 66.1, 84.7, 33.5},
    {false, false, true, 89.6, 97.6, 62.9, 65.0, 84.3, 32.1}, {false, false, false, 88.9, 97.5, 59.8, 64.8, 84.0, 30.8},
};

const PaperRow* paper_row(bool pe, bool os, bool sm) {
  for (const PaperRow& r : kPaperTable5)
    if (r.pe == pe && r.os == os && r.sm == sm) return &r;
  return nullptr;
}

struct RowSpec {
  std::string model_set;  // "shipped" or "retrained"
  std::string model_path;
  bool pe = true, os = true, sm = true;
};

std::string switches(const RowSpec& r) {
  return std::string(r.pe ? "PE" : "-") + "/" + (r.os ? "OS" : "-") + "/PM/" + (r.sm ? "SM" : "-");
}

// "<folder>/<file>" of a model path: stable across absolute / relative spellings.
std::string model_tag(const std::string& p) {
  const std::filesystem::path f(p);
  return f.parent_path().filename().string() + "/" + f.filename().string();
}

std::string short_name(const std::string& p) {
  const auto k = p.find_last_of('/');
  return k == std::string::npos ? p : p.substr(k + 1);
}

json evaluate_pair(const CotregModel& model, const PairEntry& e, const Dataset& ds, int samples) {
  LearnedRegisterOptions lo;
  lo.num_samples = samples;
  const PointCloud src = cloud_read(e.source), tgt = cloud_read(e.target);
  const RegisterResult reg = register_learned(model, src, tgt, lo);
  PointsF cs, ct;
  correspondences_points(reg.src.down.points, reg.tgt.down.points, reg.matches.corr, &cs, &ct);
  const auto it = ds.info.find({e.scene, e.target_id, e.source_id});
  const PairMetrics m = metrics_evaluate_pair(src.points, reg.T, e.T, cs, ct, it == ds.info.end() ? nullptr : &it->second);
  return {{"ok", reg.ok}, {"status", reg.status}, {"correspondences", cs.rows()}, {"inlier_ratio", m.inlier_ratio},
          {"has_info", m.has_info}, {"error2", m.error2}, {"rre_deg", m.rre_deg}, {"rte_m", m.rte_m},
          {"rmse_m", m.rmse_m}, {"success_rr", m.success_rr}, {"seconds", reg.t_total}};
}

// RR / FMR / mean IR (fractions) of the records of one benchmark.
json summarise(const std::vector<json>& recs) {
  std::vector<ThreeDMatchPairOutcome> o;
  double ir = 0;
  for (const json& r : recs) {
    o.push_back({r["scene"], r["target_id"], r["source_id"], r["has_info"], r["error2"], r["inlier_ratio"]});
    ir += r["inlier_ratio"].get<double>();
  }
  if (o.empty()) return {{"pairs", 0}};
  const RecallSummary rr = metrics_3dmatch_recall(o), fmr = metrics_feature_matching_recall(o);
  return {{"pairs", o.size()}, {"rr", rr.mean_over_scenes}, {"rr_counted", rr.counted}, {"rr_succeeded", rr.succeeded},
          {"fmr", fmr.mean_over_scenes}, {"ir", ir / double(o.size())}};
}

std::string pct(const json& s, const char* k) {
  if (!s.contains(k) || !s[k].is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", 100.0 * s[k].get<double>());
  return b;
}
std::string paper_pct(const PaperRow* p, double PaperRow::*f) {
  if (!p) return "n/a";
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", p->*f);
  return b;
}

std::string markdown(const json& result, const AblationArgs& a) {
  std::string md =
      "## Ablation (paper Table 5): PE / OS / PM / SM\n\n"
      "Ours / paper, in percent, at #Samples = " + std::to_string(a.samples) + " (RANSAC 50k on the top-n correspondences "
      "by confidence, as `cotreg eval --samples`). RR: official 3DMatch registration recall (e^2 < 0.04, pairs with "
      "j - i > 1 and a gt.info record); FMR: pairs with IR > 5 %; IR: inlier ratio at 10 cm, mean over pairs. Per "
      "benchmark column of `pairs.txt`; the denominators are tiny (see `pairs`), so one pair moves RR by 33-100 points.\n\n"
      "OS and SM are evaluation-time switches on the same weights (OS off: uniform marginals in both OT layers; SM off: "
      "xi2 = 0). PE needs its own weights: rows of the `retrained` set come from two matched short trainings (" +
      (a.retrain_note.empty() ? std::string("see below") : a.retrain_note) + "); rows of the `shipped` set use `" +
      result["model"].get<std::string>() + "`. Rows marked `extra` are not in the paper's table.\n\n"
      "`experiments/ablation/run.sh` runs this with the retrained pair when present.\n\n"
      "| model set | PE | OS | PM | SM | 3DMatch RR | FMR | IR | 3DLoMatch RR | FMR | IR | pairs (3DM / 3DLo) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const json& r : result["rows"]) {
    const bool pe = r["pe"], os = r["os"], sm = r["sm"];
    const PaperRow* p = paper_row(pe, os, sm);
    auto ck = [](bool b) { return b ? std::string("x") : std::string(" "); };
    md += "| " + r["model_set"].get<std::string>() + (p ? "" : " (extra)") + " | " + ck(pe) + " | " + ck(os) + " | x | " + ck(sm) + " | ";
    if (r.contains("needs_retraining")) {
      md += "needs retraining | | | | | | `" + r["needs_retraining"].get<std::string>() + "` |\n";
      continue;
    }
    const json& m = r["3DMatch"];
    const json& l = r["3DLoMatch"];
    md += pct(m, "rr") + " / " + paper_pct(p, &PaperRow::m_rr) + " | " + pct(m, "fmr") + " / " + paper_pct(p, &PaperRow::m_fmr) +
          " | " + pct(m, "ir") + " / " + paper_pct(p, &PaperRow::m_ir) + " | " + pct(l, "rr") + " / " +
          paper_pct(p, &PaperRow::lo_rr) + " | " + pct(l, "fmr") + " / " + paper_pct(p, &PaperRow::lo_fmr) + " | " +
          pct(l, "ir") + " / " + paper_pct(p, &PaperRow::lo_ir) + " | " + std::to_string(m.value("pairs", 0)) + " / " +
          std::to_string(l.value("pairs", 0)) + " |\n";
  }
  return md;
}

// Grouped bars: mean IR per evaluated row, 3DMatch and 3DLoMatch, with the paper's beside.
void plot_rows(const json& result, const std::string& path) {
  PlotSpec s;
  s.title = "Ablation (Table 5): inlier ratio per row, ours vs paper";
  s.ylabel = "IR (%)";
  s.y_min = 0;
  s.y_max = 100;
  PlotSeries m{"3DMatch (ours)", {}, {}, {}}, l{"3DLoMatch (ours)", {}, {}, {}}, pm{"3DMatch (paper)", {}, {}, {}},
      pl{"3DLoMatch (paper)", {}, {}, {}};
  for (const json& r : result["rows"]) {
    if (r.contains("needs_retraining")) continue;
    const PaperRow* p = paper_row(r["pe"], r["os"], r["sm"]);
    s.categories.push_back(r["model_set"].get<std::string>().substr(0, 4) + " " +
                           switches({"", "", r["pe"].get<bool>(), r["os"].get<bool>(), r["sm"].get<bool>()}));
    m.y.push_back(100.0 * r["3DMatch"].value("ir", 0.0));
    l.y.push_back(100.0 * r["3DLoMatch"].value("ir", 0.0));
    pm.y.push_back(p ? p->m_ir : 0.0);
    pl.y.push_back(p ? p->lo_ir : 0.0);
  }
  if (s.categories.empty()) return;
  s.series = {m, l, pm, pl};
  s.width = 1400;
  s.legend = PlotLegend::kTopRight;
  plot_write_png(s, path);
}

int run(Experiment& rec, const AblationArgs& a) {
  COTREG_CHECK(a.samples >= 0, "--samples must be >= 0");
  COTREG_CHECK(!a.model.empty(), "--model: no model file (and none in models/)");
  COTREG_CHECK(a.model_pe_on.empty() == a.model_pe_off.empty(), "--model-pe-on and --model-pe-off go together");
  const Dataset ds = dataset_open(a.data + "/3dmatch");
  size_t n = ds.pairs.size();
  if (a.limit > 0) n = std::min<size_t>(n, a.limit);
  COTREG_CHECK(n > 0, a.data << "/3dmatch: no pairs");

  std::vector<RowSpec> specs;
  for (const auto& [os, sm] : {std::pair{true, true}, {true, false}, {false, true}, {false, false}})
    specs.push_back({"shipped", a.model, true, os, sm});
  for (const PaperRow& p : kPaperTable5) specs.push_back({"retrained", p.pe ? a.model_pe_on : a.model_pe_off, p.pe, p.os, p.sm});

  json result = {{"model", a.model}, {"model_pe_on", a.model_pe_on}, {"model_pe_off", a.model_pe_off},
                 {"retrain_note", a.retrain_note}, {"samples", a.samples}, {"data", a.data}, {"rows", json::array()}};
  for (const RowSpec& s : specs) {
    json row = {{"model_set", s.model_set}, {"model_path", s.model_path}, {"pe", s.pe}, {"os", s.os}, {"sm", s.sm},
                {"in_paper", paper_row(s.pe, s.os, s.sm) != nullptr}};
    if (s.model_path.empty()) {
      row["needs_retraining"] =
          "experiments/ablation/train_pe.sh && experiments/ablation/run.sh";
      result["rows"].push_back(row);
      continue;
    }
    CotregModel model = cotreg_model_load(s.model_path);
    COTREG_CHECK(model.config.positional_encoding == s.pe,
                 s.model_path << ": positional_encoding is " << model.config.positional_encoding << ", the row needs " << s.pe);
    model.config.overlap_marginals = s.os;
    model.config.structural_matching = s.sm;
    std::vector<json> m, lo;
    for (size_t i = 0; i < n; ++i) {
      const PairEntry& e = ds.pairs[i];
      const std::string key = model_tag(s.model_path) + "|" + std::to_string(io_read_file(s.model_path).size()) + "|" + switches(s) +
                              "|samples=" + std::to_string(a.samples) + "|" + short_name(e.source) + "->" + short_name(e.target);
      std::fprintf(stderr, "[%s %s] pair %zu/%zu %s\n", s.model_set.c_str(), switches(s).c_str(), i + 1, n,
                   (short_name(e.source) + " -> " + short_name(e.target)).c_str());
      json r = experiment_item_or(rec, key, [&] { return evaluate_pair(model, e, ds, a.samples); });
      r["scene"] = e.scene;
      r["target_id"] = e.target_id;
      r["source_id"] = e.source_id;
      r["benchmark"] = e.benchmark;
      (e.benchmark == "3DLoMatch" ? lo : m).push_back(r);
      row["pairs"].push_back(r);
    }
    row["3DMatch"] = summarise(m);
    row["3DLoMatch"] = summarise(lo);
    result["rows"].push_back(row);
  }
  result["run"] = {{"command", experiment_command_line(rec)}, {"commit", experiment_git_commit()}};
  plot_rows(result, a.out + "/ablation_ir.png");
  const std::string md = markdown(result, a) + "\n![IR per row](ablation_ir.png)\n";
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
    return cotreg::run(e, a);
  };
  return cotreg::experiment_main(argc, argv, def);
}
