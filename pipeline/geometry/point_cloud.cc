#include "pipeline/geometry/point_cloud.h"

#include "common/check.h"

namespace cotreg {

void point_cloud_validate(const PointCloud& cloud, const std::string& what) {
  if (cloud.normals.rows() != 0 && cloud.normals.rows() != cloud.points.rows())
    throw Error(what + ": " + std::to_string(cloud.normals.rows()) + " normals for " +
                std::to_string(cloud.points.rows()) + " points");
  if (!cloud.points.allFinite()) {
    for (Eigen::Index i = 0; i < cloud.points.rows(); ++i)
      if (!cloud.points.row(i).allFinite())
        throw Error(what + ": point " + std::to_string(i) + " has a NaN/Inf coordinate");
  }
  if (!cloud.normals.allFinite()) {
    for (Eigen::Index i = 0; i < cloud.normals.rows(); ++i)
      if (!cloud.normals.row(i).allFinite())
        throw Error(what + ": normal " + std::to_string(i) + " has a NaN/Inf component");
  }
}

}  // namespace cotreg
