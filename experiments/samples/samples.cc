// experiments/samples: IR / FMR / RR vs #samples (5000 ... 250) on the 3DMatch and 3DLoMatch pairs,
// the paper's Table 1, with the figures RR vs #samples and IR vs #samples per benchmark.
//
//   build/experiment_samples [--data DIR] [--model FILE] [--out DIR] [--full] [--fresh]
//
// Writes experiments/results/samples/{results.md, table.md, table.json, run.json, pairs.jsonl,
// rr_vs_samples_<group>.png, ir_vs_samples_<group>.png}. Interrupted runs resume (pairs.jsonl).

#include "pipeline/eval/eval_experiment.h"
#include "pipeline/io/plot.h"

namespace cotreg {
namespace {

std::string label_of(const std::string& id, const EvalTableMeta& meta) {
  if (id == "cotreg-cot") return "COTReg " + meta.model_name + " (COT)";
  if (id == "cotreg-mnn") return "COTReg " + meta.model_name + " feats + mutual NN";
  if (id == "cotreg-cot-pm") return "COTReg " + meta.model_name + " (COT, PM only)";
  return id == kEvalMethodFpfh ? "FPFH" : id;
}

// One figure: `metric` ("rr" with RANSAC, or "ir") in percent vs #samples for every method of
// group g, and the paper's COTReg as a dashed line.
void plot_metric(const EvalExperimentRun& run, const EvalGroupSummary& g, const std::string& metric,
                 const std::string& path) {
  const EvalTableOptions& o = run.opts;
  PlotSpec s;
  s.title = (metric == "rr" ? "Registration recall (RANSAC-50k) vs #samples, "
                            : "Inlier ratio vs #samples, ") +
            g.group + " (" + std::to_string(g.with_gt) + " pairs)";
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
    ser.name = label_of(m.method, run.meta);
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
  if (s.series.empty()) return;
  plot_write_png(s, path);
}

int run_main(int argc, char** argv) {
  EvalExperimentArgs args;
  args.name = "samples";
  EvalTableOptions opts;
  CLI::App app{
      "experiments/samples: IR / FMR / RR vs #samples (the paper's Table 1) with RR and IR plots"};
  eval_experiment_add_options(app, &args, &opts);
  app.add_option("--samples-list", opts.samples, "the #samples n")
      ->delimiter(',')
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const EvalExperimentRun run =
      eval_experiment_run(args, opts, eval_experiment_command(argc, argv));
  std::string figures;
  for (const auto& g : run.groups) {
    if (g.group == "errors" || g.with_gt == 0) continue;
    for (const char* metric : {"rr", "ir"}) {
      const std::string png = std::string(metric) + "_vs_samples_" + g.group + ".png";
      plot_metric(run, g, metric, run.args.out + "/" + png);
      figures += "![" + std::string(metric) + " vs #samples, " + g.group + "](" + png + ")\n";
    }
  }
  return eval_experiment_report(
      run, "Experiment `samples`: IR / FMR / RR vs #samples (paper Table 1)", figures, kEvalTable1);
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  return cotreg::eval_experiment_main("experiment_samples",
                                      [&] { return cotreg::run_main(argc, argv); });
}
