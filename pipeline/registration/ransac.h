// RANSAC on putative correspondences with Open3D 0.16's semantics
// (RegistrationRANSACBasedOnCorrespondence; ../shared/docs/peer-spec.md §5.4):
//  - each iteration draws ransac_n correspondences WITH replacement, fits Kabsch (no scale),
//    runs the edge-length checker (|s_i - s_j| vs |t_i - t_j| within the similarity, all pairs)
//    and the distance checker (every sampled pair within max_correspondence_distance after T);
//  - early exit after k = log(1 - confidence) / log(1 - w^n) iterations, w = best inlier ratio
//    (confidence >= 1 never stops early: the peers' (50000, 1000) criteria);
// and three deliberate differences, each documented in docs/decisions.md:
//  - by default hypotheses are scored by correspondence inliers (|T s_k - t_k| < d), ties by
//    lower inlier RMSE, then by earlier iteration; Open3D scores by the fraction of source points
//    with any target point within d. That score is RansacScore::kOpen3dFitness (needs the two
//    clouds: ransac_register's RansacClouds overload; the FPFH pipeline uses it), and
//    open3d_fitness() reports it for any T;
//  - a final Kabsch refit on the inliers (kept only if it does not lose inliers);
//  - a best pose with at most ransac_n correspondence inliers ends as kNoSupport (Open3D returns
//  it).
// Iteration i's sample comes from a counter-based generator keyed by (seed, i), and iterations are
// evaluated in parallel blocks then accepted in index order, so the result is identical for
// any thread count and equals the sequential algorithm's.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class RansacScore {
  kCorrespondenceInliers,  // |T s_k - t_k| < d over the K correspondences
  kOpen3dFitness,          // Open3D 0.16: source-cloud points with a target-cloud point within d
};

struct RansacOptions {
  double max_correspondence_distance = 0.0375;  // metres; inlier iff |T s - t| < d (peer: 1.5 x voxel)
  int ransac_n = 3;                             // points per hypothesis, >= 3
  int max_iterations = 50000;
  double confidence = 0.999;                    // in (0, 1]; 1 = run every iteration
  double edge_length_similarity = 0.9;          // in [0, 1); 0 disables the checker
  bool distance_check = true;                   // Open3D CorrespondenceCheckerBasedOnDistance(d)
  bool refit = true;                            // Kabsch on the inliers of the best hypothesis
  uint64_t seed = 0;
  RansacScore score = RansacScore::kCorrespondenceInliers;  // kOpen3dFitness needs RansacClouds
  int block_size = 2048;                        // first parallel block; blocks double up to 16 x (performance only)
  void validate() const;
};

enum class RansacStatus {
  kOk,
  kTooFewCorrespondences,  // K < ransac_n
  kNoValidHypothesis,      // every sample failed the checkers or was degenerate
  kNoSupport,              // the best pose has no correspondence inlier beyond ransac_n (its own
                           // sample's worth): T and the counts are filled, but it is no estimate
};
const char* ransac_status_name(RansacStatus s);

struct RansacResult {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();             // final (refit) estimate
  Eigen::Matrix4d T_hypothesis = Eigen::Matrix4d::Identity();  // best minimal-sample hypothesis
  RansacStatus status = RansacStatus::kNoValidHypothesis;
  int iterations = 0;         // iterations run (< max_iterations after an early exit)
  int valid_hypotheses = 0;   // samples that passed Kabsch + checkers and were scored
  int best_iteration = -1;
  int inliers = 0;            // correspondence inliers under T
  int inliers_hypothesis = 0; // ... under T_hypothesis
  double inlier_ratio = 0;    // inliers / K
  double inlier_rmse = 0;     // RMS |T s - t| over the inliers of T
  bool refit_applied = false;
  double fitness = 0;         // kOpen3dFitness: Open3D's fitness of T (fraction of source-cloud points)
  double fitness_rmse = 0;    // ... and its inlier RMSE
};

// The clouds Open3D's score is computed on (the downsampled source and target), not owned.
struct RansacClouds {
  PointsCRef source;  // (Ns, 3)
  PointsCRef target;  // (Nt, 3)
};

// src, tgt: (K, 3); row k is putative correspondence k.
RansacResult ransac_register(PointsCRef src, PointsCRef tgt, const RansacOptions& opts);
// The same with the clouds for RansacScore::kOpen3dFitness: a hypothesis is better when more
// source-cloud points have a target-cloud point within d (ties: lower RMSE of those distances,
// then earlier iteration); the early exit uses that fitness, as Open3D does. The best
// hypothesis is refit on its correspondence inliers, kept only if the fitness does not drop.
RansacResult ransac_register(PointsCRef src, PointsCRef tgt, const RansacClouds& clouds, const RansacOptions& opts);

// Open3D's score of T: the fraction of `source` points whose nearest `target` point (tree over
// the target) is within `distance`, and the RMSE over those (Open3D's fitness / inlier_rmse).
struct Open3dScore {
  double fitness = 0;
  double inlier_rmse = 0;
  int matched = 0;
};
Open3dScore open3d_fitness(PointsCRef source, const KdTree& target_tree, const Eigen::Matrix4d& T, double distance);

// Counter-based generator used for RANSAC samples: splitmix64 of (seed, stream, counter).
uint64_t ransac_random(uint64_t seed, uint64_t iteration, uint64_t draw);

}  // namespace cotreg
