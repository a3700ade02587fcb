# tests for pipeline/: one gtest binary (pipeline_tests), files mirror the sources.
cotreg_add_tests(pipeline_tests
  SOURCES
    io/ply_test.cc
    io/pcd_test.cc
    io/npy_test.cc
    io/kitti_test.cc
    io/threedmatch_test.cc
    io/pairs_test.cc
    geometry/transform_test.cc
    geometry/subsample_test.cc
    geometry/neighbors_test.cc
  LIBS cotreg_io cotreg_geometry)
add_subdirectory(train)
