#include "pipeline/geometry/transform.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

namespace cotreg {

Transform transform_compose(const Transform& a, const Transform& b) { return a * b; }

Transform transform_inverse(const Transform& T) {
  Transform out = Transform::Identity();
  const Eigen::Matrix3d Rt = T.topLeftCorner<3, 3>().transpose();
  out.topLeftCorner<3, 3>() = Rt;
  out.topRightCorner<3, 1>() = -Rt * T.topRightCorner<3, 1>();
  return out;
}

Transform transform_from_rt(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Transform T = Transform::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = t;
  return T;
}

Transform transform_from_local(const Transform& T_local, const Eigen::Vector3d& o_src,
                               const Eigen::Vector3d& o_tgt) {
  Transform T = T_local;
  T.topRightCorner<3, 1>() += o_tgt - T_local.topLeftCorner<3, 3>() * o_src;
  return T;
}

Transform transform_to_local(const Transform& T_world, const Eigen::Vector3d& o_src,
                             const Eigen::Vector3d& o_tgt) {
  Transform T = T_world;
  T.topRightCorner<3, 1>() += T_world.topLeftCorner<3, 3>() * o_src - o_tgt;
  return T;
}

double transform_rigid_deviation(const Transform& T) {
  if (!T.allFinite()) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  return std::max({(R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
                   std::fabs(R.determinant() - 1.0),
                   (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff()});
}

bool transform_is_rigid(const Transform& T, double tol) { return transform_rigid_deviation(T) <= tol; }

double rotation_error_deg(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb) {
  const double c = std::clamp(((Ra.transpose() * Rb).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

double translation_error(const Eigen::Vector3d& ta, const Eigen::Vector3d& tb) { return (ta - tb).norm(); }

PointsF transform_points(const Transform& T, PointsCRef points) {
  PointsF out(points.rows(), 3);
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    out.row(i) = (R * points.row(i).transpose().cast<double>() + t).transpose().cast<float>();
  return out;
}

PointsF transform_normals(const Transform& T, PointsCRef normals) {
  PointsF out(normals.rows(), 3);
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  for (Eigen::Index i = 0; i < normals.rows(); ++i)
    out.row(i) = (R * normals.row(i).transpose().cast<double>()).transpose().cast<float>();
  return out;
}

PointCloud transform_cloud(const Transform& T, const PointCloud& cloud) {
  PointCloud out;
  out.points = transform_points(T, cloud.points);
  if (cloud.has_normals()) out.normals = transform_normals(T, cloud.normals);
  return out;
}

}  // namespace cotreg
