// Weighted Kabsch / Umeyama without scale: argmin_{R,t} sum_i w_i |R s_i + t - t_i|^2, via the
// SVD of the weighted cross-covariance with the determinant fix (Umeyama 1991, Eq. 39-40).
#pragma once

#include <Eigen/Core>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class KabschStatus {
  kOk,
  kTooFewPoints,  // fewer than 3 points with positive weight
  kDegenerate,    // points (nearly) collinear or coincident: rotation not determined
  kBadInput,      // NaN/Inf or negative weights, shape mismatch
};

const char* kabsch_status_name(KabschStatus s);

struct KabschResult {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // identity unless status == kOk
  KabschStatus status = KabschStatus::kBadInput;
  double rmse = 0;           // weighted RMS residual under T (kOk only)
  double singular_ratio = 0; // sigma_2 / sigma_1 of the cross-covariance (0: degenerate)
};

// src, tgt: (N, 3) corresponding points; weights: empty (all 1) or (N) >= 0.
// degenerate_tol: relative threshold on sigma_2 / sigma_1 (collinear → sigma_2 ≈ 0).
KabschResult kabsch_solve(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights = Eigen::VectorXd(),
                          double degenerate_tol = 1e-9);
// Same on double arrays, used by RANSAC's inner loop (no allocation for n <= 16).
KabschResult kabsch_solve(const Eigen::Vector3d* src, const Eigen::Vector3d* tgt, const double* weights, int n,
                          double degenerate_tol = 1e-9);

}  // namespace cotreg
