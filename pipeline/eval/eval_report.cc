#include "pipeline/eval/eval_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>

#include "common/check.h"
#include "pipeline/metrics/metrics.h"

namespace cotreg {

namespace {

// Mean of per-scene means (one scene when the pairs have none).
double scene_mean(const std::vector<std::pair<std::string, double>>& values) {
  std::map<std::string, std::pair<double, int>> by_scene;
  for (const auto& [scene, v] : values) {
    by_scene[scene].first += v;
    ++by_scene[scene].second;
  }
  if (by_scene.empty()) return 0;
  double sum = 0;
  for (const auto& [scene, acc] : by_scene) sum += acc.first / acc.second;
  return sum / static_cast<double>(by_scene.size());
}

const EvalMethodRecord* find_method(const EvalPairRecord& r, const std::string& id) {
  for (const auto& m : r.methods)
    if (m.method == id) return &m;
  return nullptr;
}

EvalGroupSummary summarise_group(const std::string& group,
                                 const std::vector<const EvalPairRecord*>& recs,
                                 const EvalTableOptions& opts) {
  EvalGroupSummary g;
  g.group = group;
  std::vector<std::string> method_ids;
  for (const EvalPairRecord* r : recs) {
    ++g.pairs;
    g.with_gt += r->has_gt;
    g.official += r->official;
    if (!r->error.empty()) {
      ++g.errors;
      continue;
    }
    for (const auto& m : r->methods)
      if (std::find(method_ids.begin(), method_ids.end(), m.method) == method_ids.end())
        method_ids.push_back(m.method);
  }
  const bool official =
      std::any_of(recs.begin(), recs.end(), [](const EvalPairRecord* r) { return r->has_info; });
  // A pair with ground truth that raised an error stays in every denominator, as a failure of
  // each method: IR 0 (so no FMR) and no pose. Leaving it out raised the recall (1 of 3 instead
  // of 1 of 5 with two failing fragments).
  std::vector<const EvalPairRecord*> failed;
  for (const EvalPairRecord* r : recs)
    if (!r->error.empty() && r->has_gt) failed.push_back(r);
  g.rr_rule = official ? "3dmatch-official"
                       : "rmse<" + std::to_string(opts.rmse_threshold).substr(0, 4) + "m";
  for (const std::string& id : method_ids) {
    EvalMethodSummary ms;
    ms.method = id;
    std::vector<const EvalMethodRecord*> mrecs;
    std::vector<const EvalPairRecord*> prs;
    for (const EvalPairRecord* r : recs) {
      if (!r->error.empty() || !r->has_gt) continue;
      const EvalMethodRecord* m = find_method(*r, id);
      if (!m) continue;
      mrecs.push_back(m);
      prs.push_back(r);
      ms.model_s += m->model_s;
      ms.n_corr += m->n_corr;
      ms.n_coarse += m->n_coarse;
    }
    ms.pairs = static_cast<int>(mrecs.size() + failed.size());
    if (!mrecs.empty()) {  // times and counts: over the pairs that ran
      ms.model_s /= static_cast<double>(mrecs.size());
      ms.n_corr /= static_cast<double>(mrecs.size());
      ms.n_coarse /= static_cast<double>(mrecs.size());
    }
    int with_cp = 0;
    double cp = 0, cpt = 0;
    for (const EvalMethodRecord* m : mrecs)
      if (m->coarse_precision >= 0) {
        ++with_cp;
        cp += m->coarse_precision;
        cpt += m->coarse_precision_top;
      }
    if (with_cp > 0) {
      ms.coarse_precision = cp / with_cp;
      ms.coarse_precision_top = cpt / with_cp;
    }
    for (size_t s = 0; s < opts.samples.size(); ++s) {
      EvalSamplesSummary ss;
      ss.samples = opts.samples[s];
      std::vector<std::pair<std::string, double>> irs;
      std::vector<ThreeDMatchPairOutcome> fm;
      for (size_t p = 0; p < mrecs.size(); ++p) {
        COTREG_CHECK(
            s < mrecs[p]->cells.size() && mrecs[p]->cells[s].samples == ss.samples,
            "eval table: record of pair " << prs[p]->index << " lacks #samples " << ss.samples);
        const EvalCell& c = mrecs[p]->cells[s];
        ss.n_mean += c.n;
        irs.push_back({prs[p]->scene, c.inlier_ratio});
        fm.push_back({prs[p]->scene, prs[p]->target_id, prs[p]->source_id, prs[p]->has_info, 0.0,
                      c.inlier_ratio});
      }
      for (const EvalPairRecord* r : failed) {
        irs.push_back({r->scene, 0.0});
        fm.push_back({r->scene, r->target_id, r->source_id, r->has_info, 0.0, 0.0});
      }
      if (!mrecs.empty()) ss.n_mean /= static_cast<double>(mrecs.size());
      ss.inlier_ratio = scene_mean(irs);
      ss.fmr = metrics_feature_matching_recall(fm, opts.fmr_threshold).mean_over_scenes;
      for (size_t k = 0; k < opts.estimators.size(); ++k) {
        EvalEstimatorSummary es;
        es.estimator = opts.estimators[k];
        std::vector<ThreeDMatchPairOutcome> rr;
        int n_reg = 0;
        for (size_t p = 0; p < mrecs.size(); ++p) {
          const EvalCell& c = mrecs[p]->cells[s];
          COTREG_CHECK(k < c.estimates.size() && c.estimates[k].estimator == es.estimator,
                       "eval table: record of pair " << prs[p]->index << " lacks estimator "
                                                     << estimator_name(es.estimator));
          const EvalEstimate& e = c.estimates[k];
          es.pose_s += e.pose_s;
          const double e2 = e.ok ? e.error2 : std::numeric_limits<double>::infinity();
          rr.push_back({prs[p]->scene, prs[p]->target_id, prs[p]->source_id, prs[p]->has_info, e2,
                        c.inlier_ratio});
          const bool counted = official ? prs[p]->official : true;
          if (counted) {
            ++es.counted;
            if (e.ok && e.success) {
              ++es.succeeded;
              es.rre_deg += e.rre_deg;
              es.rte_m += e.rte_m;
              ++n_reg;
            }
          }
        }
        for (const EvalPairRecord* r : failed) {
          rr.push_back({r->scene, r->target_id, r->source_id, r->has_info,
                        std::numeric_limits<double>::infinity(), 0.0});
          es.counted += official ? r->official : true;
        }
        if (!mrecs.empty()) es.pose_s /= static_cast<double>(mrecs.size());
        if (n_reg > 0) {
          es.rre_deg /= n_reg;
          es.rte_m /= n_reg;
        }
        if (official) {
          const RecallSummary r = metrics_3dmatch_recall(rr);
          es.rr = r.mean_over_scenes;
          es.counted = r.counted;
          es.succeeded = r.succeeded;
        } else {
          es.rr = es.counted > 0 ? static_cast<double>(es.succeeded) / es.counted : 0.0;
        }
        ss.estimates.push_back(es);
      }
      ms.by_samples.push_back(std::move(ss));
    }
    g.methods.push_back(std::move(ms));
  }
  return g;
}

}  // namespace

std::vector<EvalGroupSummary> eval_table_summarise(const std::vector<EvalPairRecord>& records,
                                                   const EvalTableOptions& opts) {
  opts.validate();
  std::vector<std::string> order = {"3DMatch", "3DLoMatch"};
  std::map<std::string, std::vector<const EvalPairRecord*>> by_group;
  for (const EvalPairRecord& r : records) {
    const std::string g =
        r.group.empty() ? "errors" : r.group;  // "": an error record of before session 34
    if (std::find(order.begin(), order.end(), g) == order.end()) order.push_back(g);
    by_group[g].push_back(&r);
  }
  std::vector<EvalGroupSummary> out;
  for (const std::string& g : order)
    if (by_group.count(g)) out.push_back(summarise_group(g, by_group[g], opts));
  return out;
}

// ---------------------------------------------------------------- the paper's numbers

bool eval_paper_table1(const std::string& metric, const std::string& group, int samples,
                       double* percent) {
  // Table 1, row "COTReg (Ours)"; columns 5000, 2500, 1000, 500, 250.
  static const std::map<std::pair<std::string, std::string>, std::vector<double>> kTable = {
      {{"ir", "3DMatch"}, {85.4, 85.7, 86.1, 86.4, 86.9}},
      {{"ir", "3DLoMatch"}, {54.2, 55.1, 56.3, 57.7, 59.3}},
      {{"fmr", "3DMatch"}, {98.5, 98.6, 98.5, 98.6, 98.6}},
      {{"fmr", "3DLoMatch"}, {89.5, 89.7, 89.7, 89.6, 89.4}},
      {{"rr", "3DMatch"}, {93.1, 92.8, 92.9, 92.5, 92.4}},
      {{"rr", "3DLoMatch"}, {80.9, 80.4, 79.7, 76.0, 74.6}}};
  static const int kSamples[5] = {5000, 2500, 1000, 500, 250};
  const auto it = kTable.find({metric, group});
  if (it == kTable.end()) return false;
  for (int k = 0; k < 5; ++k)
    if (kSamples[k] == samples) {
      *percent = it->second[k];
      return true;
    }
  return false;
}

namespace {
// Table 2, rows "COTReg (Ours)": RR 3DM, RR 3DLM, model, pose, total (s).
struct PaperTable2Row {
  const char* estimator;
  int samples;
  double rr_3dm, rr_3dlm, model_s, pose_s, total_s;
};
const PaperTable2Row kPaperTable2[] = {{"RANSAC-50k", 5000, 93.1, 80.9, 0.652, 1.463, 2.115},
                                       {"weighted SVD", 250, 87.2, 60.7, 0.652, 0.002, 0.654}};

const char* estimator_label(Estimator e) {
  switch (e) {
    case Estimator::kRansac: return "RANSAC-50k";
    case Estimator::kSvd: return "weighted SVD";
    case Estimator::kLgr: return "LGR";
  }
  return "?";
}

std::string method_label(const std::string& id, const EvalTableMeta& meta) {
  const std::string model = meta.model_name.empty() ? "COTReg" : "COTReg " + meta.model_name;
  if (id == "cotreg-cot") return model + " (ours, COT)";
  if (id == "cotreg-mnn") return model + " features + mutual NN (ours)";
  if (id == "cotreg-cot-pm") return model + " (ours, COT without SM: PM only)";
  if (id == "cotreg-cot-mnn") return model + " (ours, coarse COT, fine mutual NN)";
  if (id == "cotreg-mnn-cot") return model + " (ours, coarse mutual NN, fine COT)";
  if (id == kEvalMethodFpfh) return "FPFH (ours)";
  return id;
}

std::vector<std::string> method_ids(const std::vector<EvalGroupSummary>& groups) {
  std::vector<std::string> ids;
  for (const auto& g : groups)
    for (const auto& m : g.methods)
      if (std::find(ids.begin(), ids.end(), m.method) == ids.end()) ids.push_back(m.method);
  return ids;
}

const EvalMethodSummary* method_of(const EvalGroupSummary& g, const std::string& id) {
  for (const auto& m : g.methods)
    if (m.method == id) return &m;
  return nullptr;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Means over every pair of every group (weights: pairs per group).
double pooled(const std::vector<EvalGroupSummary>& groups, const std::string& id,
              const std::function<double(const EvalMethodSummary&)>& f) {
  double sum = 0;
  int n = 0;
  for (const auto& g : groups)
    if (const EvalMethodSummary* m = method_of(g, id)) {
      sum += f(*m) * m->pairs;
      n += m->pairs;
    }
  return n > 0 ? sum / n : 0.0;
}

int samples_index(const EvalTableOptions& opts, int samples) {
  for (size_t k = 0; k < opts.samples.size(); ++k)
    if (opts.samples[k] == samples) return static_cast<int>(k);
  return -1;
}
int estimator_index(const EvalTableOptions& opts, Estimator e) {
  for (size_t k = 0; k < opts.estimators.size(); ++k)
    if (opts.estimators[k] == e) return static_cast<int>(k);
  return -1;
}
}  // namespace

nlohmann::json eval_table_json(const std::vector<EvalGroupSummary>& groups,
                               const EvalTableMeta& meta, const EvalTableOptions& opts) {
  nlohmann::json j;
  j["meta"] = {{"model", meta.model_name},
               {"command", meta.command},
               {"dataset", meta.dataset},
               {"samples", opts.samples},
               {"ransac",
                {{"distance_m", opts.ransac.max_correspondence_distance},
                 {"max_iterations", opts.ransac.max_iterations},
                 {"confidence", opts.ransac.confidence},
                 {"seed", opts.ransac.seed}}},
               {"ir_threshold_m", opts.ir_threshold},
               {"fmr_threshold", opts.fmr_threshold},
               {"rmse_threshold_m", opts.rmse_threshold}};
  nlohmann::json jg = nlohmann::json::array();
  for (const auto& g : groups) {
    nlohmann::json methods = nlohmann::json::array();
    for (const auto& m : g.methods) {
      nlohmann::json cells = nlohmann::json::array();
      for (const auto& s : m.by_samples) {
        nlohmann::json ests = nlohmann::json::object();
        for (const auto& e : s.estimates)
          ests[estimator_name(e.estimator)] = {{"rr", e.rr},
                                                    {"counted", e.counted},
                                                    {"succeeded", e.succeeded},
                                                    {"rre_deg", e.rre_deg},
                                                    {"rte_m", e.rte_m},
                                                    {"pose_s", e.pose_s},
                                                    {"total_s", m.model_s + e.pose_s}};
        cells.push_back({{"samples", s.samples},
                         {"n_mean", s.n_mean},
                         {"inlier_ratio", s.inlier_ratio},
                         {"fmr", s.fmr},
                         {"estimators", ests}});
      }
      methods.push_back({{"method", m.method},
                         {"label", method_label(m.method, meta)},
                         {"pairs", m.pairs},
                         {"model_s", m.model_s},
                         {"n_corr_mean", m.n_corr},
                         {"n_coarse_mean", m.n_coarse},
                         {"coarse_precision", m.coarse_precision},
                         {"coarse_precision_top", m.coarse_precision_top},
                         {"by_samples", cells}});
    }
    nlohmann::json paper = nlohmann::json::object();
    for (const char* metric : {"ir", "fmr", "rr"})
      for (int n : opts.samples) {
        double v;
        if (eval_paper_table1(metric, g.group, n, &v)) paper[metric][std::to_string(n)] = v / 100.0;
      }
    jg.push_back({{"group", g.group},
                  {"pairs", g.pairs},
                  {"errors", g.errors},
                  {"with_gt", g.with_gt},
                  {"official_pairs", g.official},
                  {"rr_rule", g.rr_rule},
                  {"methods", methods},
                  {"paper_cotreg_table1", paper}});
  }
  j["groups"] = jg;
  nlohmann::json t2 = nlohmann::json::array();
  for (const auto& r : kPaperTable2)
    t2.push_back({{"estimator", r.estimator},
                  {"samples", r.samples},
                  {"rr_3dmatch", r.rr_3dm / 100},
                  {"rr_3dlomatch", r.rr_3dlm / 100},
                  {"model_s", r.model_s},
                  {"pose_s", r.pose_s},
                  {"total_s", r.total_s}});
  j["paper_cotreg_table2"] = t2;
  return j;
}

std::string eval_table_markdown(const std::vector<EvalGroupSummary>& groups,
                                const EvalTableMeta& meta, const EvalTableOptions& opts,
                                int tables) {
  std::vector<const EvalGroupSummary*> gs;
  for (const auto& g : groups)
    if (g.group != "errors") gs.push_back(&g);
  const std::vector<std::string> ids = method_ids(groups);
  std::string md = "# COTReg evaluation tables\n\n";
  md += "Dataset: `" + meta.dataset + "`" +
        (meta.model_name.empty() ? std::string() : "; model: `" + meta.model_name + "`") + ".\n";
  if (!meta.command.empty()) md += "Command: `" + meta.command + "`\n";
  md += "\nPairs:";
  for (const auto& g : groups) {
    md += " " + g.group + " " + std::to_string(g.pairs);
    if (g.group != "errors")
      md += " (" + std::to_string(g.with_gt) + " with ground truth, " + std::to_string(g.official) +
            " official; RR rule " + g.rr_rule +
            (g.errors > 0
                 ? "; " + std::to_string(g.errors) + " failed with an error, counted as failures"
                 : "") +
            ")";
    md += ";";
  }
  md += "\nRANSAC-50k: " + fmt("%.3g", opts.ransac.max_correspondence_distance * 100) +
        " cm inlier distance, " + std::to_string(opts.ransac.max_iterations) +
        " iterations, confidence " + fmt("%g", opts.ransac.confidence) + ", seed " +
        std::to_string(opts.ransac.seed) +
        ". Weighted SVD: one Kabsch fit weighted by the confidences (FPFH: unweighted). #Samples "
        "n: the n most "
        "confident correspondences (FPFH: the n smallest feature distances). IR at " +
        fmt("%g", opts.ir_threshold * 100) + " cm, FMR at IR > " +
        fmt("%g", opts.fmr_threshold * 100) + " %.\n\n";

  if (tables & kEvalTable1) {
    md += "## Table 1: IR / FMR / RR vs #samples\n\n| # Samples";
    for (const auto* g : gs)
      for (size_t k = 0; k < opts.samples.size(); ++k)
        md += " | " + (k == 0 ? g->group + " " : std::string()) + std::to_string(opts.samples[k]);
    md += " |\n|---";
    for (size_t k = 0; k < gs.size() * opts.samples.size(); ++k) md += "|---";
    md += "|\n";
    auto block = [&](const std::string& title, const char* paper_metric,
                     const std::function<std::string(const EvalMethodSummary&, size_t)>& cell) {
      md += "| **" + title + "**";
      for (size_t k = 0; k < gs.size() * opts.samples.size(); ++k) md += " | ";
      md += " |\n";
      if (paper_metric) {  // only where the paper has a figure (3DMatch / 3DLoMatch)
        std::string row = "| COTReg (paper)";
        bool any = false;
        for (const auto* g : gs)
          for (int n : opts.samples) {
            double v;
            const bool has = eval_paper_table1(paper_metric, g->group, n, &v);
            any |= has;
            row += " | " + (has ? fmt("%.1f", v) : std::string("-"));
          }
        if (any) md += row + " |\n";
      }
      for (const auto& id : ids) {
        md += "| " + method_label(id, meta);
        for (const auto* g : gs) {
          const EvalMethodSummary* m = method_of(*g, id);
          for (size_t s = 0; s < opts.samples.size(); ++s)
            md += " | " + (m && m->pairs > 0 ? cell(*m, s) : std::string("-"));
        }
        md += " |\n";
      }
    };
    block("Inlier Ratio (%)", "ir", [&](const EvalMethodSummary& m, size_t s) {
      return fmt("%.1f", 100 * m.by_samples[s].inlier_ratio);
    });
    block("Feature Matching Recall (%)", "fmr", [&](const EvalMethodSummary& m, size_t s) {
      return fmt("%.1f", 100 * m.by_samples[s].fmr);
    });
    for (size_t k = 0; k < opts.estimators.size(); ++k) {
      const bool ransac = opts.estimators[k] == Estimator::kRansac;
      block(std::string("Registration Recall (%), ") + estimator_label(opts.estimators[k]),
            ransac ? "rr" : nullptr, [&, k](const EvalMethodSummary& m, size_t s) {
              return fmt("%.1f", 100 * m.by_samples[s].estimates[k].rr);
            });
    }
    for (size_t k = 0; k < opts.estimators.size(); ++k)
      block(std::string("mean RRE (deg) / RTE (cm) of the registered pairs, ") +
                estimator_label(opts.estimators[k]),
            nullptr, [&, k](const EvalMethodSummary& m, size_t s) {
              const EvalEstimatorSummary& e = m.by_samples[s].estimates[k];
              return e.succeeded > 0 ? fmt("%.2f", e.rre_deg) + " / " + fmt("%.1f", 100 * e.rte_m)
                                     : std::string("-");
            });
    md += "\nMean correspondences used per #samples (fewer than n when a method finds fewer):";
    for (const auto& id : ids) {
      md += " " + method_label(id, meta) + ":";
      for (const auto* g : gs)
        if (const EvalMethodSummary* m = method_of(*g, id)) {
          md += " " + g->group + " [";
          for (size_t s = 0; s < m->by_samples.size(); ++s)
            md += (s ? ", " : "") + fmt("%.0f", m->by_samples[s].n_mean);
          md += "]";
        }
      md += ";";
    }
    md += "\n\n";
    bool any_cp = false;
    for (const auto* g : gs)
      for (const auto& m : g->methods) any_cp |= m.coarse_precision >= 0;
    if (any_cp) {
      md += "Coarse matches (mean count; precision: superpoints within " +
            (opts.coarse_radius > 0 ? fmt("%g", opts.coarse_radius * 100) + " cm" : std::string("one superpoint voxel")) +
            " under the ground truth, all / the " + std::to_string(kCoarseTop) + " most confident):";
      for (const auto& id : ids) {
        bool first = true;
        for (const auto* g : gs) {
          const EvalMethodSummary* m = method_of(*g, id);
          if (!m || m->coarse_precision < 0) continue;
          md += std::string(first ? " " + method_label(id, meta) + ":" : "") + " " + g->group + " " +
                fmt("%.0f", m->n_coarse) + ", " + fmt("%.1f", 100 * m->coarse_precision) + " / " +
                fmt("%.1f", 100 * m->coarse_precision_top) + " %";
          first = false;
        }
        if (!first) md += ";";
      }
      md += "\n\n";
    }
  }
  if (!(tables & kEvalTable2)) return md;

  auto table2_header = [&]() {
    md += "| Method | Estimator | Samples";
    for (const auto* g : gs) md += " | RR " + g->group;
    md += " | Model (s) | Pose (s) | Total (s) |\n|---|---|---";
    for (size_t k = 0; k < gs.size(); ++k) md += "|---";
    md += "|---|---|---|\n";
  };
  auto table2_row = [&](const std::string& id, Estimator est, int samples) {
    const int s = samples_index(opts, samples), k = estimator_index(opts, est);
    if (s < 0 || k < 0) return;
    md += "| " + method_label(id, meta) + " | " + estimator_label(est) + " | " +
          std::to_string(samples);
    for (const auto* g : gs) {
      const EvalMethodSummary* m = method_of(*g, id);
      md += " | " + (m && m->pairs > 0 ? fmt("%.1f", 100 * m->by_samples[s].estimates[k].rr)
                                       : std::string("-"));
    }
    const double model = pooled(groups, id, [](const EvalMethodSummary& m) { return m.model_s; });
    const double pose = pooled(groups, id, [&](const EvalMethodSummary& m) {
      return m.by_samples[s].estimates[k].pose_s;
    });
    md += " | " + fmt("%.3f", model) + " | " + fmt("%.3f", pose) + " | " +
          fmt("%.3f", model + pose) + " |\n";
  };
  md += "## Table 2: RANSAC-50k vs weighted SVD (times: mean per pair on this machine)\n\n";
  table2_header();
  for (const auto& r : kPaperTable2) {
    md += std::string("| COTReg (paper) | ") + r.estimator + " | " + std::to_string(r.samples);
    for (const auto* g : gs)
      md += " | " + (g->group == "3DMatch"     ? fmt("%.1f", r.rr_3dm)
                     : g->group == "3DLoMatch" ? fmt("%.1f", r.rr_3dlm)
                                               : std::string("-"));
    md += " | " + fmt("%.3f", r.model_s) + " | " + fmt("%.3f", r.pose_s) + " | " +
          fmt("%.3f", r.total_s) + " |\n";
  }
  for (const auto& id : ids) {
    table2_row(id, Estimator::kRansac, 5000);
    table2_row(id, Estimator::kSvd, 250);
  }
  md += "\n### Table 2 at every #samples (ours)\n\n";
  table2_header();
  for (const auto& id : ids)
    for (Estimator est : opts.estimators)
      for (int n : opts.samples) table2_row(id, est, n);
  md +=
      "\nModel time: network forward + matching (learned rows; the forward pass is shared by the "
      "matchers and counted in each), "
      "or downsampling + normals + FPFH + matching (FPFH). Pose time: the estimator alone.\n";
  return md;
}

}  // namespace cotreg
