#include "experiments/ablation/ablation_table.h"

#include <cstdio>
#include <limits>

#include "pipeline/metrics/metrics.h"

namespace cotreg {

using json = nlohmann::json;

const std::vector<AblationPaperRow>& ablation_paper_table5() {
  static const std::vector<AblationPaperRow> rows = {
      {true, true, true, 92.9, 98.5, 86.1, 79.7, 89.7, 55.1},   {true, true, false, 91.8, 98.0, 75.9, 74.6, 88.9, 46.4},
      {false, true, true, 90.9, 97.8, 68.3, 67.2, 85.6, 35.4},  {false, true, false, 90.2, 97.6, 63.4, 66.1, 84.7, 33.5},
      {false, false, true, 89.6, 97.6, 62.9, 65.0, 84.3, 32.1}, {false, false, false, 88.9, 97.5, 59.8, 64.8, 84.0, 30.8},
  };
  return rows;
}

const AblationPaperRow* ablation_paper_row(bool pe, bool os, bool sm) {
  for (const AblationPaperRow& r : ablation_paper_table5())
    if (r.pe == pe && r.os == os && r.sm == sm) return &r;
  return nullptr;
}

std::string ablation_switches(bool pe, bool os, bool sm) {
  return std::string(pe ? "PE" : "-") + "/" + (os ? "OS" : "-") + "/PM/" + (sm ? "SM" : "-");
}

std::vector<AblationRowSpec> ablation_row_specs(const std::string& model, const std::string& model_pe_on,
                                                const std::string& model_pe_off) {
  std::vector<AblationRowSpec> specs;
  for (const auto& [os, sm] : {std::pair{true, true}, {true, false}, {false, true}, {false, false}})
    specs.push_back({"shipped", model, true, os, sm});
  for (const AblationPaperRow& p : ablation_paper_table5())
    specs.push_back({"retrained", p.pe ? model_pe_on : model_pe_off, p.pe, p.os, p.sm});
  return specs;
}

std::string ablation_pair_name(const std::string& source, const std::string& target) {
  const auto file = [](const std::string& p) {
    const auto k = p.find_last_of('/');
    return k == std::string::npos ? p : p.substr(k + 1);
  };
  return file(source) + "->" + file(target);
}

std::string ablation_item_key(const std::string& model_id, bool pe, bool os, bool sm, int samples,
                              const std::string& source, const std::string& target) {
  return model_id + "|" + ablation_switches(pe, os, sm) + "|samples=" + std::to_string(samples) +
         "|" + ablation_pair_name(source, target);
}

json ablation_summarise(const std::vector<json>& records) {
  std::vector<ThreeDMatchPairOutcome> o;
  double ir = 0;
  for (const json& r : records) {
    // No pose is no success (an item from before "ok" was written counts by its e^2).
    const double error2 =
        r.value("ok", true) ? r["error2"].get<double>() : std::numeric_limits<double>::infinity();
    o.push_back(
        {r["scene"], r["target_id"], r["source_id"], r["has_info"], error2, r["inlier_ratio"]});
    ir += r["inlier_ratio"].get<double>();
  }
  if (o.empty()) return {{"pairs", 0}};
  const RecallSummary rr = metrics_3dmatch_recall(o), fmr = metrics_feature_matching_recall(o);
  return {{"pairs", o.size()}, {"rr", rr.mean_over_scenes}, {"rr_counted", rr.counted}, {"rr_succeeded", rr.succeeded},
          {"fmr", fmr.mean_over_scenes}, {"ir", ir / double(o.size())}};
}

json ablation_summarise_benchmarks(const json& records) {
  std::vector<json> m, lo;
  for (const json& r : records)
    (r.value("benchmark", std::string()) == "3DLoMatch" ? lo : m).push_back(r);
  return {{"3DMatch", ablation_summarise(m)}, {"3DLoMatch", ablation_summarise(lo)}};
}

namespace {

std::string pct(const json& s, const char* k) {
  if (!s.contains(k) || !s[k].is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", 100.0 * s[k].get<double>());
  return b;
}

std::string paper_pct(const AblationPaperRow* p, double AblationPaperRow::*f) {
  if (!p) return "n/a";
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", p->*f);
  return b;
}

}  // namespace

std::string ablation_markdown(const json& result, int samples, const std::string& retrain_note) {
  std::string md =
      "## Ablation (paper Table 5): PE / OS / PM / SM\n\n"
      "Ours / paper, in percent, at #Samples = " + std::to_string(samples) + " (RANSAC 50k on the top-n correspondences "
      "by confidence, as `cotreg eval --samples`). RR: official 3DMatch registration recall (e^2 < 0.04, pairs with "
      "j - i > 1 and a gt.info record); FMR: pairs with IR > 5 %; IR: inlier ratio at 10 cm, mean over pairs. Per "
      "benchmark column of `pairs.txt`; the denominators are tiny (see `pairs`), so one pair moves RR by 33-100 points.\n\n"
      "OS and SM are evaluation-time switches on the same weights (OS off: uniform marginals in both OT layers; SM off: "
      "xi2 = 0). PE needs its own weights: rows of the `retrained` set come from two matched short trainings (" +
      (retrain_note.empty() ? std::string("see below") : retrain_note) + "); rows of the `shipped` set use `" +
      result["model"].get<std::string>() + "`. Rows marked `extra` are not in the paper's table.\n\n"
      "`experiments/ablation/run.sh` runs this with the retrained pair when present.\n\n"
      "| model set | PE | OS | PM | SM | 3DMatch RR | FMR | IR | 3DLoMatch RR | FMR | IR | pairs (3DM / 3DLo) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const json& r : result["rows"]) {
    const bool pe = r["pe"], os = r["os"], sm = r["sm"];
    const AblationPaperRow* p = ablation_paper_row(pe, os, sm);
    auto ck = [](bool b) { return b ? std::string("x") : std::string(" "); };
    md += "| " + r["model_set"].get<std::string>() + (p ? "" : " (extra)") + " | " + ck(pe) + " | " + ck(os) + " | x | " + ck(sm) + " | ";
    if (r.contains("needs_retraining")) {
      md += "needs retraining | | | | | | `" + r["needs_retraining"].get<std::string>() + "` |\n";
      continue;
    }
    const json& m = r["3DMatch"];
    const json& l = r["3DLoMatch"];
    md += pct(m, "rr") + " / " + paper_pct(p, &AblationPaperRow::m_rr) + " | " + pct(m, "fmr") + " / " +
          paper_pct(p, &AblationPaperRow::m_fmr) + " | " + pct(m, "ir") + " / " + paper_pct(p, &AblationPaperRow::m_ir) + " | " +
          pct(l, "rr") + " / " + paper_pct(p, &AblationPaperRow::lo_rr) + " | " + pct(l, "fmr") + " / " +
          paper_pct(p, &AblationPaperRow::lo_fmr) + " | " + pct(l, "ir") + " / " + paper_pct(p, &AblationPaperRow::lo_ir) + " | " +
          std::to_string(m.value("pairs", 0)) + " / " + std::to_string(l.value("pairs", 0)) + " |\n";
  }
  return md;
}

PlotSpec ablation_ir_plot(const json& result) {
  PlotSpec s;
  s.title = "Ablation (Table 5): inlier ratio per row, ours vs paper";
  s.ylabel = "IR (%)";
  s.y_min = 0;
  s.y_max = 100;
  s.width = 1400;
  s.legend = PlotLegend::kTopRight;
  PlotSeries m{"3DMatch (ours)", {}, {}, {}}, l{"3DLoMatch (ours)", {}, {}, {}}, pm{"3DMatch (paper)", {}, {}, {}},
      pl{"3DLoMatch (paper)", {}, {}, {}};
  for (const json& r : result["rows"]) {
    if (r.contains("needs_retraining")) continue;
    const bool pe = r["pe"], os = r["os"], sm = r["sm"];
    const AblationPaperRow* p = ablation_paper_row(pe, os, sm);
    s.categories.push_back(r["model_set"].get<std::string>().substr(0, 4) + " " + ablation_switches(pe, os, sm));
    m.y.push_back(100.0 * r["3DMatch"].value("ir", 0.0));
    l.y.push_back(100.0 * r["3DLoMatch"].value("ir", 0.0));
    pm.y.push_back(p ? p->m_ir : 0.0);
    pl.y.push_back(p ? p->lo_ir : 0.0);
  }
  s.series = {m, l, pm, pl};
  return s;
}

}  // namespace cotreg
