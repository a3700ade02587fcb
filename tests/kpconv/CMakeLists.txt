# tests for kpconv/
cotreg_add_tests(kpconv_tests
  SOURCES
    kernel_points_test.cc
    kpconv_op_test.cc
    kpconv_test.cc
    pyramid_test.cc
    max_pool_test.cc
    blocks_test.cc
    backbone_test.cc
  LIBS cotreg_kpconv cotreg_io)

# The calibration tool end to end on real scans (a few seconds).
add_test(NAME KpconvCalibrate.VoxelisesTheCloudsBeforeCounting
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_tool_test.sh $<TARGET_FILE:cotreg_kpconv_calibrate> ${COTREG_DATA_DIR})
