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
