// The OT problems of the OT-gradient study (experiments/ot_study), built from a trained COTReg
// model's forward pass on a real pair:
//
//   coarse: the superpoint problem exactly as cotreg_match builds it (pipeline/model/cotreg.cc):
//           Cpq = cost_feature(F_p, F_q) (Eq. 10, features L2-normalised inside),
//           Cp / Cq = cost_structure(nodes, F, lambda) (Eq. 11), mu = sigmoid(overlap logits)
//           (Eq. 17; ones when the OS switch is off), options = config.coarse_ot with xi2 = 0 when
//           the SM switch is off;
//   points: the same construction on a seeded random subset of n stage-0 points per cloud with
//           their 32-d descriptors and per-point overlap scores (the fine level's problem, at a
//           chosen size): the "problem grows" axis of part (c).
//
// Ground truth travels with the coarse problem for the inlier ratios of part (a) (ot_study_ir).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ot/coupled.h"
#include "ot/extract.h"
#include "pipeline/geometry/point_cloud.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/model/cotreg.h"

namespace cotreg {

struct OtProblem {
  ot::Mat<double> Cpq;  // (N, M)
  ot::Mat<double> Cp;   // (N, N)
  ot::Mat<double> Cq;   // (M, M)
  ot::Vec<double> mu;   // (N)
  ot::Vec<double> nu;   // (M)
  ot::CoupledOtOptions options;  // the model's solver options (switches applied)
  long rows() const { return Cpq.rows(); }
  long cols() const { return Cpq.cols(); }
};

// Ground truth of a coarse problem (p_tgt = T p_src).
struct CoarseTruth {
  ot::Mat<double> overlap;    // (N, M) o_ij = (r^j_i + r^i_j) / 2 at pos_radius, as cotreg_loss
  ot::Mat<double> node_dist;  // (N, M) |T p_i - q_j| between superpoints, metres
  double pos_overlap = 0.1;   // config.coarse_pos_overlap: o_ij >= this is a positive
  double dist_radius = 0;     // superpoint voxel (last pyramid stage): the distance-inlier radius
};

// fwd: cotreg_forward of `model` on the pair. Throws cotreg::Error on an empty side.
OtProblem ot_study_coarse_problem(const CotregModel& model, const CotregForward& fwd);
CoarseTruth ot_study_coarse_truth(const CotregModel& model, const CotregForward& fwd, const Transform& T_gt);

// n points per cloud drawn without replacement by `seed` (all when a cloud has fewer).
OtProblem ot_study_point_problem(const CotregModel& model, const CotregForward& fwd, int n, uint64_t seed);

// Inlier ratios of superpoint matches (docs: experiments/README.md, "ot-study"):
//   ir_overlap  fraction with o_ij >= pos_overlap (the training positives of L_C)
//   pir         fraction with o_ij > 0 (GeoTransformer's patch inlier ratio)
//   ir_dist     fraction with |T p_i - q_j| < dist_radius
struct MatchQuality {
  int matches = 0;
  double ir_overlap = 0, pir = 0, ir_dist = 0;
};
MatchQuality ot_study_match_quality(const std::vector<ot::Match<double>>& matches, const CoarseTruth& truth);

}  // namespace cotreg
