// Learned registration: the trained COTReg network gives correspondences with confidence
// (cotreg_match), reduced to the top n by confidence (the #Samples protocol, 0 = all), then a pose
// by RANSAC (Open3D semantics, pipeline/registration/ransac.h), by one weighted SVD with the
// confidences as weights, or by local-to-global registration (pipeline/registration/lgr.h: one
// hypothesis per coarse patch pair, the correspondences grouped by CotregMatches::patch). No
// ground truth is read or used.
//
// The result reuses the classical pipeline's RegisterResult so the CLI, metrics and reports
// treat both paths alike: `src.down` / `tgt.down` are the model's stage-0 points, `matches.corr`
// the selected correspondences (feature_dist = 1 - confidence).
#pragma once

#include "pipeline/io/datasets.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/cotreg.h"
#include "pipeline/model/rotation_search.h"
#include "pipeline/registration/register.h"

namespace cotreg {

struct LearnedRegisterOptions {
  int num_samples = 0;              // top-n correspondences by confidence (5000/2500/1000/500/250), 0 = all
  Estimator estimator = Estimator::kRansac;
  RansacOptions ransac = [] {       // the peers' evaluation: 5 cm, 50k iterations, both checkers
    RansacOptions r;
    r.max_correspondence_distance = 0.05;
    r.max_iterations = 50000;
    r.confidence = 0.999;
    return r;
  }();
  LgrOptions lgr;                   // Estimator::kLgr: the peer's 3DMatch settings (0.1 m, 5 fits)
  CotregMatchOptions match;
  RotationSearchOptions rotation_search;  // group kNone (default): one forward pass, no search
  // Optional point-to-plane ICP after the estimator, as on the classical path: on the input
  // clouds resampled by `refine.voxel` (not the model's grid) with normals, distance
  // refine.icp_distance_factor x refine.voxel (the defaults: 2.5 cm grid, 1 cm). Only
  // refine.voxel*, normal_*, icp_distance_factor and icp are read.
  bool refine_icp = false;
  RegisterOptions refine;
  void validate() const;
};

// The model's input: `cloud` on the model's first voxel grid (barycentres, normals dropped).
PointCloud register_learned_voxelise(const CotregModel& model, const PointCloud& cloud);
// True when either voxelised cloud has fewer than 3 points: no pose can come of it, and the
// network's instance norms would see a single point (a zero descriptor the fine OT cannot
// normalise). register_learned and `eval --table` then report status "too_few_points" without a
// forward pass.
bool register_learned_too_few_points(const PointCloud& source_down, const PointCloud& target_down);

// The estimators' settings.
struct EstimateOptions {
  RansacOptions ransac;  // Estimator::kRansac
  LgrOptions lgr;        // Estimator::kLgr
};
// A pose from correspondences src, tgt: (K, 3) with confidences `weights` (K): RANSAC, one
// Kabsch fit weighted by `weights` (kSvd), or LGR over `groups` (K) (kLgr; empty groups: not ok,
// status "lgr: no patch groups"). Sets res->{ransac, svd or lgr, ok, status, T}.
void register_estimate(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights,
                       const std::vector<int32_t>& groups, Estimator estimator, const EstimateOptions& opts,
                       RegisterResult* res);

// Timings: t_total = model (forward + matching, and the selection RANSACs of a rotation search) +
// estimate (+ t_icp when refining). `hypothesis` (may be null) receives the rotation search's chosen hypothesis.
// register_learned_too_few_points: status "too_few_points" (not ok, no forward pass; hypothesis -1).
RegisterResult register_learned(const CotregModel& model, const PointCloud& source, const PointCloud& target,
                                const LearnedRegisterOptions& opts, double* t_model = nullptr,
                                int* hypothesis = nullptr);

// One dataset pair through the learned path, scored as `cotreg eval` scores it: the clouds read
// about their origins (cloud_read_local), registered without the ground truth, then the pose and
// the matches against e.T and ds's gt.info record of the pair, if any
// (metrics_evaluate_pair_about). Used by the training validation and the ablation experiment.
struct LearnedPairEvaluation {
  RegisterResult reg;
  PairMetrics metrics;  // of reg.T, the identity when !reg.ok: no pose is no success
  int correspondences = 0;
};
LearnedPairEvaluation register_learned_evaluate(const CotregModel& model, const PairEntry& e,
                                                const Dataset& ds,
                                                const LearnedRegisterOptions& opts);

}  // namespace cotreg
