// The figures of experiment_samples (the paper's Table 1 as plots): RR with RANSAC and IR vs
// #samples per benchmark, ours beside the paper's COTReg. samples.cc writes them.
#pragma once

#include <string>

#include "pipeline/eval/eval_report.h"
#include "pipeline/io/plot.h"

namespace cotreg {

// A method id of the eval tables ("cotreg-cot", "cotreg-mnn", "cotreg-cot-pm", "fpfh") as its
// legend entry, e.g. "COTReg cotreg-cpu-wide-v2ts (COT)".
std::string samples_method_label(const std::string& id, const EvalTableMeta& meta);

// `metric` "rr" (RANSAC's RR; no series without a RANSAC estimator) or "ir", in percent vs
// #samples (log x, o.samples as ticks), one series per method of `g` with pairs, in the tables'
// order, and the paper's COTReg as a dashed series where it has the cells. No series when there
// is nothing to draw (the caller then writes no file).
PlotSpec samples_metric_plot(const EvalTableOptions& o, const EvalTableMeta& meta, const EvalGroupSummary& g,
                             const std::string& metric);

}  // namespace cotreg
