// Aggregation of eval_table records into the paper's Table 1 (IR / FMR / RR vs #samples, RANSAC)
// and Table 2 (RANSAC-50k vs weighted SVD: RR, model / pose / total time), as JSON and Markdown
// with the paper's COTReg numbers beside ours.
//
// Per group (the pairs' benchmark: 3DMatch, 3DLoMatch; "all" elsewhere), method, #samples:
//   IR  = mean over the pairs with ground truth of the top-n inlier ratio (scene mean, then mean
//         over scenes, as FMR and RR);
//   FMR = fraction of those pairs with IR > fmr_threshold (metrics_feature_matching_recall);
//   RR  = the official 3DMatch recall (metrics_3dmatch_recall: gt.info record, j - i > 1,
//         e^2 < 0.04, scene-averaged) when the group has any gt.info record, else the fraction of
//         pairs with ground truth and RMSE < rmse_threshold (rr_rule says which);
//   RRE / RTE = means over the pairs counted as registered; times = means over the pairs.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/eval/eval_table.h"

namespace cotreg {

struct EvalEstimatorSummary {
  Estimator estimator = Estimator::kRansac;
  double rr = 0;
  int counted = 0, succeeded = 0;
  double rre_deg = 0, rte_m = 0;  // means over the successes (0 when none)
  double pose_s = 0;              // mean over the pairs
};
struct EvalSamplesSummary {
  int samples = 0;
  double n_mean =
      0;  // correspondences actually used (fewer than samples when the method has fewer)
  double inlier_ratio = 0, fmr = 0;
  std::vector<EvalEstimatorSummary> estimates;
};
struct EvalMethodSummary {
  std::string method;
  int pairs = 0;       // pairs with ground truth that entered the means
  double model_s = 0;  // mean over the pairs
  double n_corr = 0;   // mean correspondences before top-n
  // Learned rows: mean coarse matches, and the mean over the pairs that have one of the coarse
  // precision (all / top kCoarseTop; EvalMethodRecord), -1 when no pair has it.
  double n_coarse = 0, coarse_precision = -1, coarse_precision_top = -1;
  std::vector<EvalSamplesSummary> by_samples;
};
struct EvalGroupSummary {
  std::string group;
  int pairs = 0, errors = 0, with_gt = 0, official = 0;
  std::string rr_rule;  // "3dmatch-official" or "rmse<0.2m"
  std::vector<EvalMethodSummary> methods;
};

// Groups in order 3DMatch, 3DLoMatch, then others by first appearance.
std::vector<EvalGroupSummary> eval_table_summarise(const std::vector<EvalPairRecord>& records,
                                                   const EvalTableOptions& opts);

// Labels for the tables.
struct EvalTableMeta {
  std::string model_name;  // e.g. "cotreg-cpu-small-v0" (file stem), "" without a model
  std::string command;     // the command line that produced the table
  std::string dataset;
};

// The paper's COTReg numbers (Tables 1 and 2), by group ("3DMatch", "3DLoMatch") and #samples;
// false when the paper has none for that cell.
bool eval_paper_table1(const std::string& metric /* "ir" | "fmr" | "rr" */,
                       const std::string& group, int samples, double* percent);

nlohmann::json eval_table_json(const std::vector<EvalGroupSummary>& groups,
                               const EvalTableMeta& meta, const EvalTableOptions& opts);
// The header (data, command, protocol) and Table 1 and/or Table 2.
enum EvalTables { kEvalTable1 = 1, kEvalTable2 = 2, kEvalTablesBoth = 3 };
std::string eval_table_markdown(const std::vector<EvalGroupSummary>& groups,
                                const EvalTableMeta& meta, const EvalTableOptions& opts,
                                int tables = kEvalTablesBoth);

}  // namespace cotreg
