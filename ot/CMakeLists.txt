# ot/: coupled unbalanced optimal transport (Algorithm 1 of the paper) and its gradients.
add_library(cotreg_ot
  gemm.cc
  lse_screen.cc
  sinkhorn.cc
  gw.cc
  costs.cc
  coupled.cc
  extract.cc
  coupled_grad.cc
  op.cc)
target_link_libraries(cotreg_ot PUBLIC cotreg_autograd cotreg_flags cotreg_common cotreg_blas)

# Benchmarks (make bench): Google Benchmark suite and the peer-comparison driver.
cotreg_add_bench(ot_bench SOURCES bench/coupled_bench.cc LIBS cotreg_ot)
cotreg_add_bench(ot_compare SOURCES bench/ot_compare.cc LIBS cotreg_ot cotreg_io nlohmann_json::nlohmann_json)
