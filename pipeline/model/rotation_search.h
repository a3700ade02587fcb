// Test-time rotation search for a learned matcher that is not rotation invariant.
//
// A KPConv network sees coordinates, so features trained on relative rotations up to some angle
// degrade beyond it (docs/models/README.md: v1 registers 3DMatch pairs at 18-35 deg and none at
// 45 deg of residual rotation). The search turns the (voxelised) source about its centroid by
// every rotation R_k of a finite rotation group, runs the network and the matcher on each turned
// copy, and keeps the hypothesis whose correspondences agree best: the most RANSAC inliers among
// its `selection_samples` most confident correspondences. No ground truth is involved; the pose
// that wins is an ordinary estimate on the chosen correspondences.
//
// The group's covering radius bounds the rotation the network must bridge: every rotation is
// within it of some R_k (measured on 200 000 random rotations: T12 89.6, O24 62.6, I60 44.3 deg).
//
// Indices and points refer to the voxelised input source, never the turned copy, so the chosen
// correspondences plug into the estimators and the metrics unchanged. Group kNone is the plain
// path, bit for bit (the identity is not applied).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipeline/model/cotreg.h"
#include "pipeline/registration/ransac.h"

namespace cotreg {

enum class RotationGroup { kNone, kTetrahedral, kOctahedral, kIcosahedral };
const char* rotation_group_name(RotationGroup g);            // "none", "t12", "o24", "i60"
RotationGroup rotation_group_parse(const std::string& name);  // throws cotreg::Error on anything else

// The group's rotations, the identity first, then in breadth-first order from two generators
// (deterministic): 1, 12, 24 or 60 matrices.
std::vector<Eigen::Matrix3d> rotation_group(RotationGroup g);

struct RotationSearchOptions {
  RotationGroup group = RotationGroup::kNone;
  int selection_samples = 1000;  // the most confident correspondences the selection RANSAC sees (0 = all)
  RansacOptions ransac = [] {    // the selection: the evaluation's RANSAC-50k at 5 cm
    RansacOptions r;
    r.max_correspondence_distance = 0.05;
    r.max_iterations = 50000;
    r.confidence = 0.999;
    return r;
  }();
  void validate() const;  // throws cotreg::Error naming the field
};

// One matcher's result of the search.
struct SearchedMatches {
  CotregMatches matches;      // the chosen hypothesis; src points in the input source's frame
  PointsF src_nodes, tgt_nodes;  // that hypothesis's superpoints (source in the input frame)
  int hypothesis = 0;         // index into rotation_group(group)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // R_k of the chosen hypothesis
  std::vector<int> inliers;   // selection score of every hypothesis (empty for kNone)
  double match_s = 0;         // this matcher over all hypotheses
  double select_s = 0;        // the selection RANSACs
};
struct RotationSearchResult {
  std::vector<SearchedMatches> per_matcher;  // in the order of `matchers`
  double forward_s = 0;  // the network over all hypotheses (shared by the matchers)
};

// source, target: the model's input clouds (register_learned_voxelise). Throws cotreg::Error
// (naming `what`) on bad clouds, as cotreg_forward does.
RotationSearchResult cotreg_match_rotation_search(const CotregModel& model, const PointsF& source,
                                                  const PointsF& target,
                                                  const std::vector<CotregMatchOptions>& matchers,
                                                  const RotationSearchOptions& opts,
                                                  const std::string& what = "pair");

}  // namespace cotreg
