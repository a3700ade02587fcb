# ot/: coupled unbalanced optimal transport (Algorithm 1 of the paper) and its gradients.
add_library(cotreg_ot
  gemm.cc
  sinkhorn.cc
  gw.cc
  costs.cc
  coupled.cc
  extract.cc
  coupled_grad.cc
  op.cc)
target_link_libraries(cotreg_ot PUBLIC cotreg_autograd cotreg_flags cotreg_common cotreg_blas)
