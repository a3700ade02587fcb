# Reverse-mode tensor autodiff: Tensor, Tape, ops (each forward + backward), gradcheck.
add_library(cotreg_autograd
  tensor.cc
  tape.cc
  gemm.cc
  gradcheck.cc
  reference.cc
  ops/elementwise.cc
  ops/matmul.cc
  ops/reduce.cc
  ops/shape.cc
  ops/softmax.cc
  ops/index.cc
  ops/distance.cc
  ops/select.cc
  ops/norm.cc
  ops/dropout.cc
)
target_link_libraries(cotreg_autograd PUBLIC cotreg_common cotreg_flags PRIVATE cotreg_blas)
