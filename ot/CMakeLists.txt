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
# GCC 12.0-12.2 reports false (maybe-)uninitialized values inside its own AVX-512 intrinsics that
# take _mm512_undefined_pd() (Eigen's horizontal sums, max and vector log; GCC bug 105593);
# opencv PR 22512 silences the same false positive.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 12.3)
  target_compile_options(cotreg_ot PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized)
endif()

# Benchmarks (make bench): Google Benchmark suite and the peer-comparison driver.
cotreg_add_bench(ot_bench SOURCES bench/coupled_bench.cc LIBS cotreg_ot)
cotreg_add_bench(ot_compare SOURCES bench/ot_compare.cc LIBS cotreg_ot cotreg_io nlohmann_json::nlohmann_json)
