// Registration metrics (../shared/docs/peer-spec.md §6).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

// RRE = acos(clamp((tr(R_est^T R_gt) - 1) / 2)) in degrees; RTE = |t_est - t_gt| in metres.
double metrics_rre_deg(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt);
double metrics_rte(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt);
// sqrt(mean_i |T_est p_i - T_gt p_i|^2) over the source points (N, 3); 0 for an empty cloud.
double metrics_rmse(PointsCRef source, const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt);

// Official 3DMatch error (PRED computeTransformationErr): dT = T_gt^-1 T_est, q = quaternion(dR)
// with w >= 0 (nibabel mat2quat), xi = [dt; q_x, q_y, q_z], e^2 = xi^T Sigma xi / Sigma(0, 0).
double metrics_3dmatch_error2(const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt,
                              const Eigen::Matrix<double, 6, 6>& info);
constexpr double k3DMatchRecallThreshold2 = 0.2 * 0.2;  // success iff e^2 < 0.04

// The same information matrix about the source point `origin`: 3DMatch builds Sigma as the sum of
// A_p^T A_p, A_p = [I, -2 [p]x], over the source points p, so e^2 is (to first order) the mean
// squared point error, a figure of the frame only through the approximation. For points
// p = origin + p_l, A_p = A_{p_l} M with M = [I, -2 [origin]x; 0, I], so the matrix of the p_l is
// M^-T Sigma M^-1 (Sigma(0, 0) unchanged). Use it with poses about that origin
// (transform_to_local): far from the origin the first-order error of the files' frame is
// swamped by the second-order term (|p| theta^2 / 2: 67 m at 5.4e6 m and 0.3 deg).
Eigen::Matrix<double, 6, 6> metrics_3dmatch_info_about(const Eigen::Matrix<double, 6, 6>& info,
                                                       const Eigen::Vector3d& origin);

// Fraction of correspondences (src_k, tgt_k) with |T_gt src_k - tgt_k| < threshold (0 if K = 0).
double metrics_inlier_ratio(PointsCRef src, PointsCRef tgt, const Eigen::Matrix4d& T_gt, double threshold = 0.10);

// KITTI: success iff RRE < 5 deg and RTE < 2 m.
bool metrics_kitti_success(double rre_deg, double rte_m);

// One evaluated 3DMatch pair, as input to the scene-averaged recalls.
struct ThreeDMatchPairOutcome {
  std::string scene;
  int target_id = 0;  // i
  int source_id = 0;  // j
  bool has_info = false;
  double error2 = 0;        // metrics_3dmatch_error2 (when has_info)
  double inlier_ratio = 0;  // metrics_inlier_ratio at 10 cm
};

struct SceneRecall {
  std::string scene;
  int counted = 0;    // pairs in the denominator
  int succeeded = 0;
  double recall = 0;
};

struct RecallSummary {
  std::vector<SceneRecall> scenes;  // in order of first appearance
  double mean_over_scenes = 0;      // the official figure
  int counted = 0;
  int succeeded = 0;
};

// Registration recall: only pairs with a gt.info record and j - i > 1 count (every such pair,
// including the first record of a scene: no off-by-one); scene recall, then the mean over scenes.
RecallSummary metrics_3dmatch_recall(const std::vector<ThreeDMatchPairOutcome>& pairs);
// Feature-matching recall: fraction of pairs with IR > ir_threshold (strict, PRED/COFI), over all
// pairs (consecutive ones included), per scene then averaged over scenes.
RecallSummary metrics_feature_matching_recall(const std::vector<ThreeDMatchPairOutcome>& pairs, double ir_threshold = 0.05);

}  // namespace cotreg

namespace cotreg {

// Every per-pair figure `cotreg eval` reports, from one estimate.
struct PairMetrics {
  double rre_deg = 0, rte_m = 0, rmse_m = 0;
  double inlier_ratio = 0;  // putative correspondences at 10 cm under T_gt
  bool has_info = false;
  double error2 = 0;        // official 3DMatch e^2 (has_info)
  bool success_rmse = false;   // RMSE < 0.2 m (the peers' success flag)
  bool success_rr = false;     // e^2 < 0.04 (has_info)
  bool success_kitti = false;  // RRE < 5 deg and RTE < 2 m
};

// source: the full source cloud (RMSE); corr_src / corr_tgt: (K, 3) putative matches (IR);
// info: the gt.info matrix or nullptr.
PairMetrics metrics_evaluate_pair(PointsCRef source, const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt,
                                  PointsCRef corr_src, PointsCRef corr_tgt, const Eigen::Matrix<double, 6, 6>* info);

// The same for clouds about their own origins (a file's point = origin + local point,
// cloud_read_local): source, T_est and the matches about the origins; T_gt and info as the files
// have them, converted here (transform_to_local, metrics_3dmatch_info_about). The errors are
// those of the local frames: RTE about the source's origin, not the lever to the files' origin.
PairMetrics metrics_evaluate_pair_about(const Eigen::Vector3d& origin_src,
                                        const Eigen::Vector3d& origin_tgt, PointsCRef source,
                                        const Eigen::Matrix4d& T_est, const Eigen::Matrix4d& T_gt,
                                        PointsCRef corr_src, PointsCRef corr_tgt,
                                        const Eigen::Matrix<double, 6, 6>* info);

}  // namespace cotreg
