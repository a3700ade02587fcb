// Training curves of a `cotreg train` run: reads train_log.csv (columns in pipeline/train/trainer.cc,
// kCsvHeader) and plots the total loss and its four parts (paper Eq. 14: coarse circle + coarse
// overlap BCE + fine circle + fine matchability BCE) against the step, as PNG (pipeline/io/plot.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/io/plot.h"

namespace cotreg {

// The loss columns of train_log.csv, one entry per logged step (file order).
struct TrainLogRows {
  std::vector<double> step, total, coarse_circle, coarse_bce, fine_circle, fine_bce;
};

// Reads train_log.csv. Columns are found by name in the header (extra columns are ignored).
// Throws cotreg::Error naming the file (and line) on a missing file or column, a malformed or
// non-finite number, or a log without rows.
TrainLogRows train_log_read(const std::string& csv_path);

struct TrainPlotOptions {
  // Trailing moving average over the last `window` logged steps (fewer at the start of the run):
  // batch-1 losses are very noisy, and a 50-step window keeps a 2000-step run's trend readable
  // while still showing the first few hundred steps. 1 = raw values.
  int window = 50;
  int width = 900, height = 540;
  void validate() const;  // throws cotreg::Error naming the field
};

// Trailing moving average: out[i] = mean(v[max(0, i - window + 1) .. i]).
std::vector<double> train_moving_average(const std::vector<double>& v, int window);

// The plot of total + the four parts (moving averages) vs step. A log of one row (a 1-step run)
// draws each value as a marker (a line needs two points) on an axis of that one step.
PlotSpec train_log_plot_spec(const TrainLogRows& rows, const TrainPlotOptions& opts = {});
// Plots train_log_plot_spec of the log into `png_path` (atomic write).
void train_log_plot(const std::string& csv_path, const std::string& png_path, const TrainPlotOptions& opts = {});

}  // namespace cotreg
