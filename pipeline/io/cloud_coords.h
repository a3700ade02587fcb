// Coordinates as a reader decoded them (double), and how they become a float32 PointCloud.
//
// cotreg works in float32, which keeps 24 significant bits: a coordinate of magnitude m is held to
// m * 2^-24. That is harmless for a scan in its own frame, but a cloud far from its file's origin
// (georeferenced LiDAR: x ~ 5e5, y ~ 5e6 m in UTM, where float32 resolves 0.5 m) would lose its
// detail silently. Such a cloud is "far": its largest |coordinate| exceeds kCloudFarRatio times its
// extent (the largest side of its bounding box), so float32 would round it by more than
// 2^-24 * 128 = 7.6e-6 of the extent. The rule is scale-free: it does not depend on the units.
//  - cloud_coords_file_frame keeps the file's frame and refuses a far cloud whose file holds
//    more precision than float32 keeps (a double or text file), naming the file and the loss;
//    a far float32 file loses nothing more here and is read as before.
//  - cloud_coords_local re-expresses a far cloud about its bounding-box centre (the origin,
//    double): world = origin + point. `cotreg register`, `eval` and `ransac` read clouds this
//    way and report the pose in the files' frames (transform_from_local,
//    pipeline/geometry/transform.h); training, its validation and `crops` work in the local
//    frames (the ground truth converted in, transform_to_local).
#pragma once

#include <Eigen/Core>
#include <string>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

struct CloudCoords {
  PointsD points;   // (N, 3) as in the file
  PointsF normals;  // (N, 3) or (0, 3)
};

// A cloud about its own origin: the file's point p is origin + cloud.points row (to float32).
struct LocalCloud {
  PointCloud cloud;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // zero unless the file's cloud is far
};

constexpr double kCloudFarRatio = 128;

// True when max |coordinate| > kCloudFarRatio * extent (false for an empty cloud or zero extent).
bool cloud_coords_far(const PointsD& points);

// The file's frame. Throws cotreg::Error "<name>: ..." for a far cloud that float32 would round.
PointCloud cloud_coords_file_frame(CloudCoords&& coords, const std::string& name);

// Origin zero and the file's frame (bit for bit cloud_coords_file_frame) unless the cloud is
// far; then origin = the bounding-box centre and points = float(p - origin).
LocalCloud cloud_coords_local(CloudCoords&& coords);

// A float32 cloud's coordinates as CloudCoords (exact).
CloudCoords cloud_coords_of(PointCloud&& cloud);

}  // namespace cotreg
