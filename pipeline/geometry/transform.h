// Rigid transforms as 4x4 double matrices T = [R t; 0 0 0 1], p' = R p + t.
#pragma once

#include <Eigen/Core>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

using Transform = Eigen::Matrix4d;

// a ∘ b: apply b first, then a.
Transform transform_compose(const Transform& a, const Transform& b);
// [R^T, -R^T t] (exact for rigid T; no general matrix inverse).
Transform transform_inverse(const Transform& T);
Transform transform_from_rt(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
// How far T is from rigid: the largest of |R^T R - I| (entrywise), |det R - 1| and the last
// row's distance from [0 0 0 1]; +inf if T has a non-finite entry.
double transform_rigid_deviation(const Transform& T);
// True if transform_rigid_deviation(T) <= tol.
bool transform_is_rigid(const Transform& T, double tol = 1e-6);

// Poses between clouds held about origins (world = origin + local point; LocalCloud,
// pipeline/io/cloud_coords.h). With p_t = T p_s in the world and p_t' = T' p_s' locally:
// T = [R, t' + o_t - R o_s], T' = [R, t - o_t + R o_s]; R is the same. Each inverts the other.
Transform transform_from_local(const Transform& T_local, const Eigen::Vector3d& o_src,
                               const Eigen::Vector3d& o_tgt);
Transform transform_to_local(const Transform& T_world, const Eigen::Vector3d& o_src,
                             const Eigen::Vector3d& o_tgt);

// Geodesic rotation error in degrees: acos(clamp((trace(R_a^T R_b) - 1) / 2)).
double rotation_error_deg(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb);
// |t_a - t_b| (metres).
double translation_error(const Eigen::Vector3d& ta, const Eigen::Vector3d& tb);

// points: (N, 3) → (N, 3) transformed (computed in double, stored as float).
PointsF transform_points(const Transform& T, PointsCRef points);
// normals rotate only.
PointsF transform_normals(const Transform& T, PointsCRef normals);
PointCloud transform_cloud(const Transform& T, const PointCloud& cloud);

}  // namespace cotreg
