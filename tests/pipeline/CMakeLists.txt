# tests for pipeline/: one gtest binary (pipeline_tests), files mirror the sources.
cotreg_add_tests(pipeline_tests
  SOURCES
    io/ply_test.cc
    io/pcd_test.cc
    io/npy_test.cc
    io/kitti_test.cc
    io/threedmatch_test.cc
    io/pairs_test.cc
    io/transform_text_test.cc
    io/datasets_test.cc
    io/fuzz_corpus_test.cc
    io/plot_test.cc
    geometry/transform_test.cc
    geometry/subsample_test.cc
    geometry/neighbors_test.cc
    geometry/normals_test.cc
    registration/fpfh_test.cc
    registration/kabsch_test.cc
    registration/matching_test.cc
    registration/ransac_test.cc
    registration/icp_test.cc
    registration/register_test.cc
    metrics/metrics_test.cc
  LIBS cotreg_io cotreg_geometry cotreg_registration cotreg_metrics)
add_subdirectory(train)
add_subdirectory(model)
