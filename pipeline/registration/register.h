// The classical end-to-end pipeline: voxel subsample → normals → FPFH → feature matching →
// RANSAC (or one Kabsch fit on all matches) → optional point-to-plane ICP.
// Parameters are relative to the voxel size by default, as in ../shared/peers/open3d_fpfh_ransac.py.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/geometry/normals.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/registration/fpfh.h"
#include "pipeline/registration/icp.h"
#include "pipeline/registration/kabsch.h"
#include "pipeline/registration/lgr.h"
#include "pipeline/registration/matching.h"
#include "pipeline/registration/ransac.h"

namespace cotreg {

// kLgr (local-to-global, lgr.h) needs correspondences grouped by patch pair: the learned path only.
enum class Estimator { kRansac, kSvd, kLgr };
// "ransac" / "svd" / "lgr": the names the CLI, configs and result files use.
const char* estimator_name(Estimator e);
// Parses a name of estimator_name; false (e untouched) for anything else.
bool estimator_parse(const std::string& name, Estimator* e);

struct RegisterOptions {
  double voxel = 0.025;               // metres
  VoxelMode voxel_mode = VoxelMode::kBarycentre;  // Open3D's voxel_down_sample takes voxel means
  VoxelAnchor voxel_anchor = VoxelAnchor::kOpen3d;  // ... on its grid (min bound - v/2; docs/decisions.md)
  double normal_radius_factor = 2.0;  // normals: radius = factor x voxel, max_nn 30
  int normal_max_nn = 30;
  double fpfh_radius_factor = 5.0;    // FPFH: radius = factor x voxel, max_nn 100
  int fpfh_max_nn = 100;
  MatchOptions match;                 // mutual on, Open3D's fallback
  Estimator estimator = Estimator::kRansac;
  double ransac_distance_factor = 1.5;  // RANSAC inlier distance = factor x voxel
  RansacOptions ransac;                 // its max_correspondence_distance is overwritten from the factor
  RansacScore ransac_score = RansacScore::kOpen3dFitness;  // overwrites ransac.score: Open3D's (docs/decisions.md)
  bool refine_icp = false;
  double icp_distance_factor = 0.4;     // ICP distance = factor x voxel
  IcpOptions icp;                       // its distances are overwritten from the factor
  // Called with each of RegisterResult::warnings as soon as it is known (after both clouds'
  // descriptors, before matching, which a wrong voxel makes slow), e.g. to print it while the
  // rest runs. Unset: the warnings are only in the result.
  std::function<void(const std::string& warning)> on_warning;
  void validate() const;
};

// Downsampled cloud with normals and descriptors.
struct PreparedCloud {
  PointCloud down;       // (M, 3) + normals
  FloatMatrix features;  // (M, 33)
  int num_degenerate_normals = 0;  // points of `down` with < 3 neighbours within the normal radius
  double t_downsample = 0, t_normals = 0, t_features = 0;  // seconds
};

struct RegisterResult {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  bool ok = false;        // an estimate was produced (RANSAC/SVD status ok)
  std::string status;     // "ok" or the failing stage's status
  PreparedCloud src, tgt;
  MatchResult matches;
  RansacResult ransac;    // when estimator == kRansac
  KabschResult svd;       // when estimator == kSvd
  LgrResult lgr;          // when estimator == kLgr (learned path)
  IcpResult icp;          // when refine_icp
  double t_match = 0, t_estimate = 0, t_icp = 0, t_total = 0;  // seconds
  int64_t src_superpoints = 0, tgt_superpoints = 0;  // learned path: the coarse level's superpoints (FPFH: 0)
  // What the reports print as "warning: ..." (JSON "warnings"): register_degenerate_warning.
  std::vector<std::string> warnings;
};

PreparedCloud register_prepare(const PointCloud& cloud, const RegisterOptions& opts);
// opts.ransac with its distance from the factor (ransac_distance_factor x voxel) and ransac_score.
RansacOptions ransac_options_of(const RegisterOptions& opts);
// opts.icp with its distance from the factor: icp_distance_factor x voxel.
IcpOptions icp_options_of(const RegisterOptions& opts);
// The refinement step of both paths: ICP from res->T on the prepared clouds (tgt_down with
// normals); sets res->icp, res->t_icp and, unless ICP found no correspondences, res->T.
void register_refine_icp(const PointCloud& src_down, const PointCloud& tgt_down, const RegisterOptions& opts,
                         RegisterResult* res);
// The first two steps of register_prepare: `cloud` on the opts.voxel grid with normals (radius
// normal_radius_factor x voxel), what ICP refines on. Sets the two timings and the count of
// degenerate normals (< 3 neighbours in the radius) when given.
PointCloud register_downsample(const PointCloud& cloud, const RegisterOptions& opts,
                               double* t_downsample = nullptr, double* t_normals = nullptr,
                               int* num_degenerate = nullptr);
// When at least a quarter of a prepared cloud's points have no neighbourhood at the normal radius,
// its normals and FPFH descriptors are degenerate (most descriptors alike): the voxel does not fit
// the points' spacing, e.g. clouds in millimetres under the default 2.5 cm, or sparse LiDAR.
// Returns the warning naming `side`, the count, the radius and the voxel; empty otherwise.
std::string register_degenerate_warning(const PreparedCloud& c, const RegisterOptions& opts,
                                        const char* side);
RegisterResult register_pair(const PointCloud& source, const PointCloud& target, const RegisterOptions& opts);

// Both clouds hold at least 3 points, else cotreg::Error "WHO: the source (target) cloud has n points
// (need >= 3)": the check both register paths (register_pair, register_learned) make before any work.
void register_check_cloud_sizes(const PointCloud& source, const PointCloud& target, const char* who);

}  // namespace cotreg
