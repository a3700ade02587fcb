// experiments/estimators: RANSAC-50k vs weighted SVD on the same correspondences: RR and model /
// pose / total time per pair (the paper's Table 2), with two figures.
//
//   build/experiment_estimators [--data DIR] [--model FILE] [--out DIR] [--full] [--fresh]
//
// Writes experiments/results/estimators/{results.md, table.md, table.json, run.json, pairs.jsonl,
// rr_by_estimator.png, time_by_estimator.png}. Interrupted runs resume (pairs.jsonl).
#include <algorithm>

#include "pipeline/eval/eval_experiment.h"
#include "pipeline/io/plot.h"

namespace cotreg {
namespace {

std::string short_label(const std::string& id) {
  if (id == "cotreg-cot") return "COT";
  if (id == "cotreg-mnn") return "MNN";
  if (id == "cotreg-cot-pm") return "COT-PM";
  return id == kEvalMethodFpfh ? "FPFH" : id;
}

// The paper's two settings: RANSAC-50k on the top 5000, weighted SVD on the top 250.
struct Setting {
  Estimator estimator;
  int samples;
  const char* name;
};
const Setting kSettings[] = {{Estimator::kRansac, 5000, "RANSAC@5000"},
                             {Estimator::kSvd, 250, "SVD@250"}};

int index_of(const std::vector<int>& v, int x) {
  for (size_t k = 0; k < v.size(); ++k)
    if (v[k] == x) return static_cast<int>(k);
  return -1;
}

void write_figures(const EvalExperimentRun& run) {
  const EvalTableOptions& o = run.opts;
  std::vector<std::string> ids;
  for (const auto& g : run.groups)
    for (const auto& m : g.methods)
      if (std::find(ids.begin(), ids.end(), m.method) == ids.end()) ids.push_back(m.method);
  PlotSpec rr, tm;
  rr.title = "Registration recall by estimator (" + run.meta.model_name + ")";
  rr.ylabel = "RR (%)";
  rr.y_min = 0;
  rr.y_max = 110;  // room for the bar labels
  rr.bar_values = true;
  tm.title = "Time per pair by estimator, this machine";
  tm.ylabel = "seconds per pair";
  tm.bar_values = true;
  std::vector<std::pair<std::string, Setting>> cats;
  for (const auto& id : ids)
    for (const Setting& s : kSettings)
      if (index_of(o.samples, s.samples) >= 0 &&
          std::find(o.estimators.begin(), o.estimators.end(), s.estimator) != o.estimators.end())
        cats.push_back({id, s});
  if (cats.empty()) return;
  for (const auto& [id, s] : cats) {
    rr.categories.push_back(short_label(id) + " " + s.name);
    tm.categories.push_back(short_label(id) + " " + s.name);
  }
  for (const auto& g : run.groups) {
    if (g.group == "errors" || g.with_gt == 0) continue;
    PlotSeries ser;
    ser.name = g.group;
    for (const auto& [id, s] : cats) {
      double v = 0;
      for (const auto& m : g.methods)
        if (m.method == id && m.pairs > 0) {
          const int si = index_of(o.samples, s.samples);
          for (const auto& e : m.by_samples[si].estimates)
            if (e.estimator == s.estimator) v = 100 * e.rr;
        }
      ser.y.push_back(v);
    }
    rr.series.push_back(ser);
  }
  PlotSeries model{"model (forward + matching)", {}, {}}, pose{"pose (estimator)", {}, {}};
  for (const auto& [id, s] : cats) {
    double msum = 0, psum = 0;
    int n = 0;
    for (const auto& g : run.groups)
      for (const auto& m : g.methods)
        if (m.method == id && m.pairs > 0) {
          const int si = index_of(o.samples, s.samples);
          for (const auto& e : m.by_samples[si].estimates)
            if (e.estimator == s.estimator) psum += e.pose_s * m.pairs;
          msum += m.model_s * m.pairs;
          n += m.pairs;
        }
    model.y.push_back(n ? msum / n : 0.0);
    pose.y.push_back(n ? psum / n : 0.0);
  }
  tm.series = {model, pose};
  rr.width = tm.width = 1000;
  if (!rr.series.empty()) plot_write_png(rr, run.args.out + "/rr_by_estimator.png");
  plot_write_png(tm, run.args.out + "/time_by_estimator.png");
}

int run_main(int argc, char** argv) {
  EvalExperimentArgs args;
  args.name = "estimators";
  EvalTableOptions opts;
  CLI::App app{
      "experiments/estimators: RANSAC-50k vs weighted SVD, RR and model / pose / total time (the "
      "paper's Table 2)"};
  eval_experiment_add_options(app, &args, &opts);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const EvalExperimentRun run =
      eval_experiment_run(args, opts, eval_experiment_command(argc, argv));
  write_figures(run);
  return eval_experiment_report(
      run, "Experiment `estimators`: RANSAC-50k vs weighted SVD (paper Table 2)",
      "![RR by estimator](rr_by_estimator.png)\n![time by estimator](time_by_estimator.png)\n",
      kEvalTable2);
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  return cotreg::eval_experiment_main("experiment_estimators",
                                      [&] { return cotreg::run_main(argc, argv); });
}
