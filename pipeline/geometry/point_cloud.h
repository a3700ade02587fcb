// PointCloud: plain data. points (N, 3) float32 row-major; normals empty or (N, 3).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>

namespace cotreg {

// (N, 3) float32, row-major so that row i is the contiguous triple of point i.
using PointsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PointsD = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
// Read-only view of (N, 3) float row-major storage (a PointsF, a Map of a buffer, ...).
using PointsCRef = Eigen::Ref<const PointsF>;

struct PointCloud {
  PointsF points;   // (N, 3), metres
  PointsF normals;  // (N, 3) unit vectors, or (0, 3) when absent

  Eigen::Index size() const { return points.rows(); }
  bool has_normals() const { return normals.rows() == points.rows() && points.rows() > 0; }
};

// Throws cotreg::Error naming `what` if any coordinate (or normal) is NaN/Inf or the normals
// table has the wrong row count.
void point_cloud_validate(const PointCloud& cloud, const std::string& what);

}  // namespace cotreg
