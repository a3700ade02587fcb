// The paper's Table 1 / Table 2 evaluation (issue 6 "Evaluation"; issue 7 "samples", "estimators").
//
// Per pair the network runs ONCE (cotreg_forward, then cotreg_match once per matcher); its
// correspondences, ordered by confidence, are reused for every #samples n (the n most confident)
// and for every estimator (RANSAC-50k at 5 cm, weighted SVD). FPFH with the same estimators is the
// classical row at the same sample counts (its mutual matches ordered by feature distance).
//
// Inference (eval_table_infer) sees the two clouds and nothing else; the ground truth enters only
// in eval_table_score. eval_table_run appends one JSON line per finished pair, so an interrupted
// run resumes without redoing finished pairs. Aggregation and the tables: eval_report.h.
// Decisions (top-n, RR rule, matcher definitions): docs/decisions.md, "Evaluation tables".
#pragma once

#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/io/cloud_coords.h"
#include "pipeline/io/datasets.h"
#include "pipeline/model/cotreg.h"
#include "pipeline/model/rotation_search.h"
#include "pipeline/registration/register.h"

namespace cotreg {

struct EvalTableOptions {
  std::vector<int> samples = {5000, 2500, 1000, 500,
                              250};  // #Samples of Table 1 (top n by confidence)
  std::vector<Matcher> matchers = {Matcher::kCoupledOt,
                                   Matcher::kMutualNn};  // learned rows (need a model)
  bool fpfh = true;                                      // the FPFH row
  std::vector<Estimator> estimators = {Estimator::kRansac, Estimator::kSvd};
  RansacOptions ransac = [] {  // RANSAC-50k as the peers run it: 5 cm, 50k iterations; every row
    RansacOptions r;
    r.max_correspondence_distance = 0.05;
    r.max_iterations = 50000;
    r.confidence = 0.999;
    return r;
  }();
  LgrOptions lgr;                // Estimator::kLgr (learned rows; the FPFH row has no patch groups)
  RegisterOptions fpfh_options;  // FPFH row: voxel 2.5 cm, normals / FPFH radii, mutual matching
  double ir_threshold = 0.10;    // m: inlier residual (IR)
  double fmr_threshold = 0.05;   // FMR: IR above this
  double rmse_threshold = 0.2;   // m: RR where no gt.info record exists
  // m: a coarse match is correct when its superpoints are within this distance under the
  // ground truth; 0 = the model's superpoint voxel (the last pyramid stage's, 0.4 m for
  // cpu-small). A node-distance proxy of GeoTransformer's patch inlier ratio.
  double coarse_radius = 0;
  // Learned rows with a fine OT level: how each fine plan becomes correspondences.
  FineExtraction fine_extraction = FineExtraction::kRowColUnion;
  FineConfidence fine_confidence = FineConfidence::kPatchMax;
  int max_coarse = 0;  // learned rows: the most confident coarse matches kept (0 = all)
  // Learned rows: test-time rotation search (pipeline/model/rotation_search.h) over this group,
  // the selection RANSAC (`ransac` above) on each hypothesis's `rotation_selection_samples` most
  // confident correspondences. kNone: one forward pass.
  RotationGroup rotation_group = RotationGroup::kNone;
  int rotation_selection_samples = 1000;
  double rotation_spin_deg = 30;  // kPlane's spin step
  void validate() const;         // throws cotreg::Error naming the field
};

// The coarse precision's "top" counts this many most confident coarse matches.
constexpr int kCoarseTop = 64;

// Method ids in records and tables: "cotreg-cot", "cotreg-mnn", "fpfh".
std::string eval_method_id(Matcher m);
extern const char* const kEvalMethodFpfh;

// One (method, n, estimator) pose; the fields after `pose_s` are filled by eval_table_score.
struct EvalEstimate {
  Estimator estimator = Estimator::kRansac;
  bool ok = false;  // a pose was produced
  std::string status;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  double pose_s = 0;  // estimator wall time
  double rre_deg = 0, rte_m = 0, rmse_m = 0;
  double error2 = 0;     // official 3DMatch e^2 (pair has a gt.info record)
  bool success = false;  // e^2 < 0.04 with gt.info, else RMSE < rmse_threshold
};

// The n most confident correspondences of one method (n <= samples when fewer exist).
struct EvalCell {
  int samples = 0;
  int n = 0;
  double inlier_ratio = 0;              // ground truth: fraction of the n within ir_threshold
  std::vector<EvalEstimate> estimates;  // in EvalTableOptions::estimators order
};

struct EvalMethodRecord {
  std::string method;
  std::string status = "ok";  // "ok", or why no correspondences (coarse OT status)
  double model_s =
      0;  // learned: shared forward + this matcher; FPFH: downsample + normals + FPFH + matching
  int n_corr = 0;    // all correspondences before top-n
  int n_coarse = 0;  // learned: coarse (superpoint) matches
  // Learned, with ground truth: the share of coarse matches whose two superpoints lie within
  // EvalTableOptions::coarse_radius of each other under the ground truth (all of them, and the
  // kCoarseTop most confident); -1 when not computed (FPFH, no ground truth, no coarse match).
  double coarse_precision = -1, coarse_precision_top = -1;
  int hypothesis = -1;  // learned, with a rotation search: the chosen rotation's index, else -1
  std::vector<int> hypothesis_inliers;  // ... and every hypothesis's selection score (RANSAC inliers)
  std::vector<Eigen::Matrix4d> hypothesis_T;  // ... and its selection pose (scripts/rotation_search_diag.py)
  std::string
      digest;  // FNV-1a 64 of the ordered correspondences and weights (hex): bit-identity checks
  std::vector<EvalCell> cells;  // in EvalTableOptions::samples order
};

struct EvalPairRecord {
  int index = 0;  // position in the dataset
  std::string source, target, scene;
  std::string group;  // the pair's benchmark ("3DMatch", "3DLoMatch") or "all"
  int source_id = -1, target_id = -1;
  bool has_gt = false, has_info = false;
  bool official = false;  // counts for the official recall: gt.info record and j - i > 1
  int64_t n_src_points = 0, n_tgt_points = 0;  // input clouds
  double forward_s = 0;  // the network's forward pass (shared by the matchers; all hypotheses)
  std::vector<EvalMethodRecord> methods;
  // Non-empty: the pair failed (message); only the fields above `n_src_points` are set, and a
  // pair with ground truth counts in its group as a failure of every method (IR 0, no pose).
  std::string error;
};

// A method's ordered correspondences: src, tgt (K, 3) best first, weight (K).
struct EvalMethodInference {
  EvalMethodRecord record;  // cells hold n and the poses; ground-truth fields unset
  PointsF src, tgt;
  std::vector<float> weight;  // learned: confidence; FPFH: 1
  std::vector<int32_t> group;  // learned: (K) coarse patch pair of each correspondence (LGR); FPFH: empty
  PointsF coarse_src, coarse_tgt;  // learned: (n_coarse, 3) superpoints of the coarse matches, best first
  double coarse_radius = 0;        // the radius coarse precision uses (m)
};
struct EvalPairInference {
  int64_t n_src_points = 0, n_tgt_points = 0;
  double forward_s = 0;
  std::vector<EvalMethodInference> methods;  // learned matchers (when model != nullptr), then FPFH
};

// Inference on one pair: no ground truth in reach. model may be null (FPFH rows only).
EvalPairInference eval_table_infer(const CotregModel* model, const PointCloud& source,
                                   const PointCloud& target, const EvalTableOptions& opts);
// The record of `e` from its inference; scores against e.T when e.has_gt. info may be null.
// The clouds are held about their origins (cloud_read_local; zero unless a file's cloud is far):
// the inference's points and poses are about them, e.T and info are the files'. Scoring converts
// those in (transform_to_local, metrics_3dmatch_info_about: the errors of the local frames, as
// `cotreg eval` reports them) and the record's poses are in the files' frame.
EvalPairRecord eval_table_score(const PairEntry& e, int index,
                                const Eigen::Matrix<double, 6, 6>* info, const LocalCloud& source,
                                const Eigen::Vector3d& target_origin, const EvalPairInference& inf,
                                const EvalTableOptions& opts);

nlohmann::json eval_record_to_json(const EvalPairRecord& r);
EvalPairRecord eval_record_from_json(
    const nlohmann::json& j);  // throws cotreg::Error on a malformed record

struct EvalRunOptions {
  std::string jsonl;   // per-pair records; "" = keep them in memory only
  bool fresh = false;  // ignore (overwrite) an existing jsonl instead of resuming
  int limit = 0;       // first N pairs (0 = all)
  // Called before each pair and once at the end: (done, total, label).
  std::function<void(int, int, const std::string&)> progress;
};

// What a resumed run must match: dataset, model file (path and FNV-1a of its bytes), every option.
nlohmann::json eval_table_config(const std::string& dataset, const std::string& model_path,
                                 const EvalTableOptions& opts);

// The shipped weights: the last models/cotreg-*.bin in name order (v1 after v0), looked up in
// ./models, then in the source tree's models/ (COTREG_SOURCE_DIR); "" when there is none.
std::string eval_find_shipped_model();

// Runs every pair of ds (reading each pair's clouds; a failing pair becomes a record with
// `error`). With a jsonl: line 1 is {"config": config}; resuming requires the same config (else
// cotreg::Error naming the file); records already there are kept (a failed pair is tried again),
// a torn last line is dropped.
// Returns the records in dataset order.
std::vector<EvalPairRecord> eval_table_run(const Dataset& ds, const CotregModel* model,
                                           const EvalTableOptions& opts,
                                           const nlohmann::json& config, const EvalRunOptions& run);

}  // namespace cotreg
