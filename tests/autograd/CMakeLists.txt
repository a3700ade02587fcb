cotreg_add_tests(autograd_tests
  SOURCES
    tensor_test.cc
    tape_test.cc
    gemm_test.cc
    gradcheck_test.cc
    custom_op_test.cc
    ops/elementwise_test.cc
    ops/matmul_test.cc
    ops/reduce_test.cc
    ops/shape_test.cc
    ops/softmax_test.cc
    ops/index_test.cc
    ops/distance_test.cc
    ops/select_test.cc
    ops/norm_test.cc
    ops/dropout_test.cc
  LIBS cotreg_autograd)
