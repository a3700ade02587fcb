# pipeline/: low layer (io, geometry) used by every module, then the classical registration
# pipeline, metrics and the `cotreg` CLI.

# ---- low layer
add_library(cotreg_geometry
  geometry/point_cloud.cc
  geometry/transform.cc
  geometry/subsample.cc
  geometry/neighbors.cc)
target_link_libraries(cotreg_geometry PUBLIC cotreg_common cotreg_flags nanoflann::nanoflann)

add_library(cotreg_io
  io/file_util.cc
  io/ply.cc
  io/pcd.cc
  io/npy.cc
  io/kitti.cc
  io/threedmatch.cc
  io/pairs.cc
  io/cloud_io.cc)
target_link_libraries(cotreg_io PUBLIC cotreg_geometry cotreg_common cotreg_flags)
target_sources(cotreg_geometry PRIVATE geometry/normals.cc)

# ---- high layer: classical registration, metrics
add_library(cotreg_registration
  registration/fpfh.cc
  registration/kabsch.cc
  registration/matching.cc
  registration/ransac.cc
  registration/icp.cc
  registration/register.cc)
target_link_libraries(cotreg_registration PUBLIC cotreg_geometry cotreg_common cotreg_flags Ceres::ceres)

add_library(cotreg_metrics metrics/metrics.cc)
target_link_libraries(cotreg_metrics PUBLIC cotreg_geometry cotreg_common cotreg_flags)

# ---- training data (issue 6)
add_subdirectory(train)
add_subdirectory(model)
