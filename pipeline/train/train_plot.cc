#include "pipeline/train/train_plot.h"

#include <cmath>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"

namespace cotreg {

void TrainPlotOptions::validate() const {
  COTREG_CHECK(window >= 1, "train plot: window must be >= 1, got " << window);
  COTREG_CHECK(width >= 240 && height >= 240, "train plot: size " << width << "x" << height << " below 240x240");
}

TrainLogRows train_log_read(const std::string& csv_path) {
  COTREG_CHECK(io_is_file(csv_path), "train log: cannot read '" << csv_path << "' (no such file)");
  const std::string text = io_read_file(csv_path);
  const std::vector<std::string_view> lines = io_split_lines(text);
  COTREG_CHECK(!lines.empty(), "train log: " << csv_path << " is empty (no header)");
  const std::vector<std::string_view> header = io_split_tokens(lines[0], /*commas=*/true);
  auto column = [&](const char* name) {
    for (size_t k = 0; k < header.size(); ++k)
      if (header[k] == name) return k;
    COTREG_CHECK(false, "train log: " << csv_path << " has no '" << name << "' column in its header");
    return size_t(0);
  };
  const size_t c_step = column("step"), c_total = column("total"), c_cc = column("coarse_circle"),
               c_cb = column("coarse_bce"), c_fc = column("fine_circle"), c_fb = column("fine_bce");
  TrainLogRows r;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    const std::vector<std::string_view> tok = io_split_tokens(lines[i], /*commas=*/true);
    COTREG_CHECK(tok.size() >= header.size() - 1,  // the trailing pair name may be empty
                 "train log: " << csv_path << ":" << i + 1 << ": " << tok.size() << " fields, header has " << header.size());
    auto num = [&](size_t c, const char* what) {
      COTREG_CHECK(c < tok.size(), "train log: " << csv_path << ":" << i + 1 << ": no " << what << " field");
      return io_expect_double(tok[c], csv_path, i + 1, what);
    };
    r.step.push_back(num(c_step, "step"));
    r.total.push_back(num(c_total, "total"));
    r.coarse_circle.push_back(num(c_cc, "coarse_circle"));
    r.coarse_bce.push_back(num(c_cb, "coarse_bce"));
    r.fine_circle.push_back(num(c_fc, "fine_circle"));
    r.fine_bce.push_back(num(c_fb, "fine_bce"));
  }
  COTREG_CHECK(!r.step.empty(), "train log: " << csv_path << " has a header but no rows");
  return r;
}

std::vector<double> train_moving_average(const std::vector<double>& v, int window) {
  COTREG_CHECK(window >= 1, "moving average: window must be >= 1, got " << window);
  std::vector<double> out(v.size());
  double sum = 0;
  for (size_t i = 0; i < v.size(); ++i) {
    sum += v[i];
    if (i >= size_t(window)) sum -= v[i - window];
    out[i] = sum / double(std::min(i + 1, size_t(window)));
  }
  return out;
}

void train_log_plot(const std::string& csv_path, const std::string& png_path, const TrainPlotOptions& opts) {
  plot_write_png(train_log_plot_spec(train_log_read(csv_path), opts), png_path);
}

PlotSpec train_log_plot_spec(const TrainLogRows& r, const TrainPlotOptions& opts) {
  opts.validate();
  const bool one_row = r.step.size() == 1;
  PlotSpec s;
  s.title = "Training loss (moving average over " + std::to_string(opts.window) + " steps)";
  s.xlabel = "step";
  s.ylabel = "loss";
  s.width = opts.width, s.height = opts.height;
  auto add = [&](const char* name, const std::vector<double>& v, bool dashed) {
    PlotSeries ps{name, r.step, train_moving_average(v, opts.window)};
    ps.style.marker = one_row ? PlotMarker::kCircle : PlotMarker::kNone;  // one point has no line
    ps.style.dashed = dashed;
    ps.style.line_width = dashed ? 1.5 : 2.0;
    s.series.push_back(std::move(ps));
  };
  add("total", r.total, false);
  add("coarse circle", r.coarse_circle, true);
  add("coarse overlap BCE", r.coarse_bce, true);
  add("fine circle", r.fine_circle, true);
  add("fine matchability BCE", r.fine_bce, true);
  bool nonneg = true;  // losses are >= 0: start the axis at 0 unless a log says otherwise
  for (const PlotSeries& ps : s.series)
    for (double v : ps.y) nonneg = nonneg && v >= 0;
  if (nonneg) s.y_min = 0;
  if (one_row) {  // the step's own tick, half a step either side (the plot's default was -1..1 at
                  // step 0)
    s.x_min = r.step[0] - 0.5;
    s.x_max = r.step[0] + 0.5;
    s.x_ticks = {r.step[0]};
  }
  return s;
}

}  // namespace cotreg
