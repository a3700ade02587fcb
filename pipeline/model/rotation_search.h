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
// kPlane instead uses the clouds' dominant planes (rotation_hypotheses) to place hypotheses
// where indoor relative rotations are (the 3DMatch validation pairs: 3-14 deg from the nearest).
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

// kPlane is not a group but a data-driven set (rotation_hypotheses): indoor scans are dominated
// by a few planes (floor, walls), so the relative rotation is close to one that maps the
// source's dominant plane normal onto one of the target's three principal plane normals.
enum class RotationGroup { kNone, kTetrahedral, kOctahedral, kIcosahedral, kPlane };
const char* rotation_group_name(RotationGroup g);            // "none", "t12", "o24", "i60", "plane"
RotationGroup rotation_group_parse(const std::string& name);  // throws cotreg::Error on anything else

// The group's rotations, the identity first, then in breadth-first order from two generators
// (deterministic): 1, 12, 24 or 60 matrices. Throws cotreg::Error for kPlane (data-driven).
std::vector<Eigen::Matrix3d> rotation_group(RotationGroup g);

// The principal plane directions of a cloud: d1 = the normal direction shared by the most points
// (|n . d| > cos tol), d2 = the same among the normals perpendicular to d1 (|n . d1| < sin tol),
// orthogonalised, d3 = d1 x d2; each refined as the mean of its sign-aligned inlier normals.
// Normals by local PCA (radius, 30 neighbours). Candidates are every k-th normal (at most 2000),
// ties to the first: deterministic.
struct PlaneFrame {
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns d1, d2, d3 (a rotation)
  double fraction1 = 0, fraction2 = 0;                  // share of the normals along d1, d2
};
PlaneFrame plane_frame(PointsCRef points, double normal_radius, double tol_deg = 10.0);

// The hypotheses a search tries, the identity first. Fixed groups: rotation_group(g). kPlane:
// the identity, then for each of the target's axes a in (d1, -d1, d2, -d2, d3, -d3) and each spin
// angle 0, spin_deg, ... < 360 about a, the rotation Spin(a) Align(source d1 -> a): 1 + 6 x
// 360 / spin_deg rotations (73 at 30 deg). Any rotation whose source d1 lands on a target axis is
// then within spin_deg / 2 of a hypothesis (plus the frames' own error, a few degrees). A cloud
// of fewer than 3 points has no frame: kPlane is then the identity alone (the plain path).
std::vector<Eigen::Matrix3d> rotation_hypotheses(RotationGroup g, PointsCRef source, PointsCRef target,
                                                 double normal_radius, double spin_deg = 30.0);

struct RotationSearchOptions {
  RotationGroup group = RotationGroup::kNone;
  int selection_samples = 1000;  // the most confident correspondences the selection RANSAC sees (0 = all)
  double spin_deg = 30;          // kPlane: spin step about the aligned axis (must divide 360)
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
  int hypothesis = 0;         // index into rotation_hypotheses(group, ...)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // R_k of the chosen hypothesis
  std::vector<int> inliers;   // selection score of every hypothesis (empty for kNone)
  std::vector<Eigen::Matrix4d> poses;  // every hypothesis's selection RANSAC pose (identity if none)
  // Phase times over all hypotheses. Hypotheses run one per thread, so each phase's summed
  // time is scaled to its share of the search's wall time (unscaled on one thread).
  double match_s = 0;         // this matcher over all hypotheses
  double select_s = 0;        // the selection RANSACs
};
struct RotationSearchResult {
  std::vector<SearchedMatches> per_matcher;  // in the order of `matchers`
  double forward_s = 0;  // the network over all hypotheses (shared by the matchers)
};

// source, target: the model's input clouds (register_learned_voxelise). Throws cotreg::Error
// (naming `what`) on bad clouds, as cotreg_forward does. With more than one hypothesis and more
// than one OpenMP thread (outside a parallel region), the hypotheses run one per thread; the
// result is the serial search's bit for bit (every stage is thread-count independent; the
// winner is the most inliers, ties to the earlier hypothesis).
RotationSearchResult cotreg_match_rotation_search(const CotregModel& model, const PointsF& source,
                                                  const PointsF& target,
                                                  const std::vector<CotregMatchOptions>& matchers,
                                                  const RotationSearchOptions& opts,
                                                  const std::string& what = "pair");

}  // namespace cotreg
