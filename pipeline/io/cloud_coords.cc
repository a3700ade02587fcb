#include "pipeline/io/cloud_coords.h"

#include <cmath>
#include <cstdio>

#include "common/check.h"

namespace cotreg {

namespace {
double largest_side(const PointsD& p) {
  return (p.colwise().maxCoeff() - p.colwise().minCoeff()).maxCoeff();
}
}  // namespace

bool cloud_coords_far(const PointsD& points) {
  if (points.rows() == 0) return false;
  const double extent = largest_side(points);
  return extent > 0 && points.cwiseAbs().maxCoeff() > kCloudFarRatio * extent;
}

PointCloud cloud_coords_file_frame(CloudCoords&& coords, const std::string& name) {
  const PointsD& p = coords.points;
  PointCloud c;
  c.points = p.cast<float>();
  c.normals = std::move(coords.normals);
  if (cloud_coords_far(p)) {
    const double loss = (c.points.cast<double>() - p).cwiseAbs().maxCoeff();
    if (loss > 0) {
      const double reach = p.cwiseAbs().maxCoeff(), extent = largest_side(p);
      char buf[400];
      std::snprintf(buf, sizeof buf,
                    ": the coordinates reach %.6g, %.0f times the cloud's extent (%.6g), where "
                    "float32 rounds them by up to %.3g: refused rather than read coarsened. "
                    "`cotreg register`, `eval` (without --table), `ransac`, `train` and `crops` "
                    "re-centre such a cloud themselves; elsewhere subtract an offset first",
                    reach, reach / extent, extent, loss);
      throw Error(name + buf);
    }
  }
  return c;
}

LocalCloud cloud_coords_local(CloudCoords&& coords) {
  LocalCloud out;
  const PointsD& p = coords.points;
  if (cloud_coords_far(p)) {
    out.origin = 0.5 * (p.colwise().maxCoeff() + p.colwise().minCoeff()).transpose();
    out.cloud.points = (p.rowwise() - out.origin.transpose()).cast<float>();
  } else {
    out.cloud.points = p.cast<float>();
  }
  out.cloud.normals = std::move(coords.normals);
  return out;
}

CloudCoords cloud_coords_of(PointCloud&& cloud) {
  CloudCoords c;
  c.points = cloud.points.cast<double>();
  c.normals = std::move(cloud.normals);
  return c;
}

}  // namespace cotreg
