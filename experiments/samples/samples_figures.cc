#include "experiments/samples/samples_figures.h"

#include "common/check.h"

namespace cotreg {

std::string samples_method_label(const std::string& id, const EvalTableMeta& meta) {
  if (id == "cotreg-cot") return "COTReg " + meta.model_name + " (COT)";
  if (id == "cotreg-mnn") return "COTReg " + meta.model_name + " feats + mutual NN";
  if (id == "cotreg-cot-pm") return "COTReg " + meta.model_name + " (COT, PM only)";
  return id == kEvalMethodFpfh ? "FPFH" : id;
}

PlotSpec samples_metric_plot(const EvalTableOptions& o, const EvalTableMeta& meta, const EvalGroupSummary& g,
                             const std::string& metric) {
  COTREG_CHECK(metric == "rr" || metric == "ir", "samples figure: metric must be rr or ir, got '" << metric << "'");
  PlotSpec s;
  s.title = (metric == "rr" ? "Registration recall (RANSAC-50k) vs #samples, " : "Inlier ratio vs #samples, ") + g.group +
            " (" + std::to_string(g.with_gt) + " pairs)";
  s.xlabel = "#samples (top n by confidence)";
  s.ylabel = metric == "rr" ? "RR (%)" : "IR (%)";
  s.log_x = true;
  s.y_min = 0;
  s.y_max = 105;
  for (int n : o.samples) s.x_ticks.push_back(n);
  int ransac = -1;
  for (size_t k = 0; k < o.estimators.size(); ++k)
    if (o.estimators[k] == Estimator::kRansac) ransac = static_cast<int>(k);
  int color = 0;
  for (const auto& m : g.methods) {
    if (m.pairs == 0) continue;
    PlotSeries ser;
    ser.name = samples_method_label(m.method, meta);
    ser.style.color = color++;
    for (const auto& c : m.by_samples) {
      if (metric == "rr" && ransac < 0) break;
      ser.x.push_back(c.samples);
      ser.y.push_back(100 * (metric == "rr" ? c.estimates[ransac].rr : c.inlier_ratio));
    }
    if (!ser.x.empty()) s.series.push_back(ser);
  }
  PlotSeries paper;
  paper.name = "COTReg (paper)";
  paper.style.dashed = true;
  paper.style.marker = PlotMarker::kSquare;
  paper.style.color = color;
  for (int n : o.samples) {
    double v;
    if (eval_paper_table1(metric, g.group, n, &v)) {
      paper.x.push_back(n);
      paper.y.push_back(v);
    }
  }
  if (!paper.x.empty()) s.series.push_back(paper);
  return s;
}

}  // namespace cotreg
