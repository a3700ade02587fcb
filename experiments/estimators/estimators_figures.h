// The figures of experiment_estimators (the paper's Table 2 as bars): RR per (method, setting)
// and benchmark, and the model / pose time per pair. estimators.cc writes them.
#pragma once

#include <string>
#include <vector>

#include "pipeline/eval/eval_report.h"
#include "pipeline/io/plot.h"

namespace cotreg {

// The paper's two settings: RANSAC-50k on the top 5000, weighted SVD on the top 250.
struct EstimatorSetting {
  Estimator estimator;
  int samples;
  const char* name;  // "RANSAC@5000", "SVD@250"
};
const std::vector<EstimatorSetting>& estimators_paper_settings();

// "COT", "MNN", "COT-PM", "FPFH" (the method ids of the eval tables), else the id itself.
std::string estimators_short_label(const std::string& id);

struct EstimatorFigures {
  // One category per (method, setting) the run has (both its #samples and its estimator), methods
  // in order of first appearance over the groups.
  // rr: one series per group with ground truth (not "errors"): RR in percent, 0 where the group
  //     lacks the method. time: "model (forward + matching)" and "pose (estimator)", seconds per
  //     pair, means over every group's pairs weighted by their counts.
  PlotSpec rr, time;
  bool any = false;  // false: no category (nothing to draw)
};
EstimatorFigures estimators_figures(const EvalTableOptions& o, const EvalTableMeta& meta,
                                    const std::vector<EvalGroupSummary>& groups);

// Writes rr_by_estimator.png and time_by_estimator.png into out_dir and returns their Markdown
// links. A figure the run cannot draw (nothing at all, or no RR without ground truth) is neither
// linked nor left from an earlier run into the folder, where it would stand for this one.
std::string estimators_write_figures(const EstimatorFigures& f, const std::string& out_dir);

}  // namespace cotreg
