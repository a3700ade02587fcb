// Normals by local PCA: the eigenvector of the smallest eigenvalue of the covariance of the
// hybrid neighbourhood (the max_nn nearest points within radius, the point itself included),
// as Open3D's EstimateNormals(KDTreeSearchParamHybrid). Open3D leaves the sign arbitrary;
// we orient every normal consistently (towards a viewpoint by default).
#pragma once

#include <Eigen/Core>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

enum class NormalOrientation {
  kTowardsViewpoint,  // n · (viewpoint - p) >= 0 (scans: the sensor is at the origin)
  kAlongAxis,         // n · axis >= 0
  kNone,              // the eigen solver's sign
};

struct NormalOptions {
  double radius = 0.05;  // metres (Open3D peer: 2 x voxel)
  int max_nn = 30;       // cap on the neighbourhood (nearest first)
  NormalOrientation orientation = NormalOrientation::kTowardsViewpoint;
  Eigen::Vector3d viewpoint = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  void validate() const;
};

struct NormalResult {
  PointsF normals;          // (N, 3) unit
  int num_degenerate = 0;   // points with < 3 neighbours: normal set to the orientation axis / viewpoint direction
};

// Throws cotreg::Error on invalid options or non-finite points. OpenMP over points.
NormalResult normals_estimate(PointsCRef points, const NormalOptions& opts);

}  // namespace cotreg
