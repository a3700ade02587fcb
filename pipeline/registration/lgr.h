// Local-to-global registration (LGR; GeoTransformer's LocalGlobalRegistration, Qin et al. 2022,
// ../shared/docs/peer-spec.md §5.1): correspondences come in groups (the fine matches of one
// coarse patch pair). Each group with >= min_group correspondences gives one weighted-Kabsch
// hypothesis from its own correspondences; every hypothesis is scored by its inliers
// (|T s_k - t_k| < acceptance_radius) over ALL correspondences; the best one is refined by
// weighted Kabsch on weights x inlier mask, refinement_steps fits in all (the hypothesis fit
// counts as the first, as in the peer's num_refinement_steps = 5).
//
// LgrLocal::kTriplets replaces the one fit per group by every triplet of the group's local_top
// most confident correspondences (C(8, 3) = 56 per group): a patch-guided, exhaustive RANSAC.
// It is for weak features, where a patch's correspondences are mostly outliers and one weighted
// fit of them all is wrong. There is no edge-length check: a patch's triangles are a few cm
// across, and RANSAC's 0.9 similarity rejected nearly all of them on real matches, true ones
// included (docs/decisions.md, "LGR").
//
// Deterministic and seed-free: no sampling. Ties in the inlier count go to the lower inlier
// RMSE, then the lower group id (groups are numbered best coarse match first). When no group
// gives a hypothesis, the peer's degenerate case: one weighted Kabsch fit on all
// correspondences (status kAllCorrespondences).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class LgrLocal {
  kFit,       // one weighted Kabsch fit per group (GeoTransformer)
  kTriplets,  // every triplet of the group's local_top most confident correspondences
};
const char* lgr_local_name(LgrLocal l);                     // "fit", "triplets"
bool lgr_local_parse(const std::string& name, LgrLocal* l);  // false (l untouched) for other names

struct LgrOptions {
  double acceptance_radius = 0.1;  // metres; inlier iff |T s - t| < r (peer: 0.1 3DMatch, 0.6 KITTI)
  int min_group = 3;               // correspondences a group needs to give a hypothesis, >= 3
  int refinement_steps = 5;        // weighted Kabsch fits in all, >= 1 (1: the best hypothesis as is)
  LgrLocal local = LgrLocal::kFit;
  int local_top = 8;               // kTriplets: correspondences per group it draws from, in [3, 16]
  void validate() const;           // throws cotreg::Error
};

enum class LgrStatus {
  kOk,
  kAllCorrespondences,  // no group gave a hypothesis: one weighted fit on all correspondences
  kFailed,              // fewer than 3 usable correspondences, or every fit degenerate
};
const char* lgr_status_name(LgrStatus s);  // "ok", "all_correspondences", "failed"

struct LgrResult {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  LgrStatus status = LgrStatus::kFailed;
  int hypotheses = 0;          // (non-degenerate) hypotheses scored: one per group for kFit
  int best_group = -1;         // group id of the chosen hypothesis (-1: none)
  int hypothesis_inliers = 0;  // its inliers before refinement
  int inliers = 0;             // inliers of T (after refinement)
  double inlier_rmse = 0;      // RMS residual of those inliers under T
};

// src, tgt: (K, 3) correspondences; weights: (K) >= 0 (confidences); groups: (K) group id >= 0
// per correspondence (ids need not be contiguous). Throws cotreg::Error on mismatched sizes,
// NaN/Inf points or weights, negative weights or group ids.
LgrResult lgr_register(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights,
                       const std::vector<int32_t>& groups, const LgrOptions& opts = {});

}  // namespace cotreg
