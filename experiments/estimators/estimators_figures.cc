#include "experiments/estimators/estimators_figures.h"

#include <algorithm>
#include <cstdio>

namespace cotreg {

namespace {

int index_of(const std::vector<int>& v, int x) {
  for (size_t k = 0; k < v.size(); ++k)
    if (v[k] == x) return static_cast<int>(k);
  return -1;
}

}  // namespace

const std::vector<EstimatorSetting>& estimators_paper_settings() {
  static const std::vector<EstimatorSetting> s = {{Estimator::kRansac, 5000, "RANSAC@5000"}, {Estimator::kSvd, 250, "SVD@250"}};
  return s;
}

std::string estimators_short_label(const std::string& id) {
  if (id == "cotreg-cot") return "COT";
  if (id == "cotreg-mnn") return "MNN";
  if (id == "cotreg-cot-pm") return "COT-PM";
  return id == kEvalMethodFpfh ? "FPFH" : id;
}

EstimatorFigures estimators_figures(const EvalTableOptions& o, const EvalTableMeta& meta,
                                    const std::vector<EvalGroupSummary>& groups) {
  EstimatorFigures f;
  std::vector<std::string> ids;
  for (const auto& g : groups)
    for (const auto& m : g.methods)
      if (std::find(ids.begin(), ids.end(), m.method) == ids.end()) ids.push_back(m.method);
  PlotSpec& rr = f.rr;
  PlotSpec& tm = f.time;
  rr.title = "Registration recall by estimator (" + meta.model_name + ")";
  rr.ylabel = "RR (%)";
  rr.y_min = 0;
  rr.y_max = 110;  // room for the bar labels
  rr.bar_values = true;
  tm.title = "Time per pair by estimator, this machine";
  tm.ylabel = "seconds per pair";
  tm.bar_values = true;
  rr.width = tm.width = 1000;
  std::vector<std::pair<std::string, EstimatorSetting>> cats;
  for (const auto& id : ids)
    for (const EstimatorSetting& s : estimators_paper_settings())
      if (index_of(o.samples, s.samples) >= 0 &&
          std::find(o.estimators.begin(), o.estimators.end(), s.estimator) != o.estimators.end())
        cats.push_back({id, s});
  if (cats.empty()) return f;
  f.any = true;
  for (const auto& [id, s] : cats) {
    rr.categories.push_back(estimators_short_label(id) + " " + s.name);
    tm.categories.push_back(estimators_short_label(id) + " " + s.name);
  }
  for (const auto& g : groups) {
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
    for (const auto& g : groups)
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
  return f;
}

std::string estimators_write_figures(const EstimatorFigures& f, const std::string& out_dir) {
  std::string links;
  auto figure = [&](bool drawn, const PlotSpec& plot, const std::string& png,
                    const std::string& alt) {
    const std::string path = out_dir + "/" + png;
    if (!drawn) {
      std::remove(path.c_str());
      return;
    }
    plot_write_png(plot, path);
    links += "![" + alt + "](" + png + ")\n";
  };
  figure(f.any && !f.rr.series.empty(), f.rr, "rr_by_estimator.png", "RR by estimator");
  figure(f.any, f.time, "time_by_estimator.png", "time by estimator");
  return links;
}

}  // namespace cotreg
