// Point-to-plane ICP refinement solved with Ceres and a robust loss.
// Each outer iteration: nearest target point of every transformed source point (k-d tree);
// pairs closer than max_correspondence_distance enter
//     min_{dR, dt} sum_i rho( (n_i · (dR (T s_i) + dt - q_i))^2 )
// (dR as angle-axis, rho = Huber or Cauchy with scale loss_scale); T <- [dR dt] T.
// Stops when the update is below the tolerances or after max_iterations.
#pragma once

#include <Eigen/Core>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class RobustLoss { kNone, kHuber, kCauchy };

struct IcpOptions {
  double max_correspondence_distance = 0.01;  // metres (peer: 0.4 x voxel)
  int max_iterations = 30;
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale = 0.005;                 // metres: residual scale of the robust loss
  double rotation_tolerance_deg = 1e-4;      // stop when the update rotates less than this ...
  double translation_tolerance = 1e-6;       // ... and translates less than this (metres)
  int solver_iterations = 10;                // Ceres iterations per outer step
  void validate() const;
};

enum class IcpStatus { kConverged, kMaxIterations, kNoCorrespondences };
const char* icp_status_name(IcpStatus s);

struct IcpResult {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  IcpStatus status = IcpStatus::kNoCorrespondences;
  int iterations = 0;
  double fitness = 0;      // fraction of source points with a target point within the distance (under T)
  double inlier_rmse = 0;  // RMS point-to-point distance over those
  int correspondences = 0;
};

// target must have normals. T_init: initial source → target estimate.
IcpResult icp_refine(const PointCloud& source, const PointCloud& target, const Eigen::Matrix4d& T_init,
                     const IcpOptions& opts);

}  // namespace cotreg
