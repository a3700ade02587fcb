# kpconv/: kernel dispositions, the fused rigid KPConv op, neighbour pyramids, blocks, backbone.
add_library(cotreg_kpconv
  kernel_points.cc
  kpconv_op.cc
  kpconv.cc
  pyramid.cc
  max_pool.cc
  blocks.cc
  backbone.cc
)
target_link_libraries(cotreg_kpconv PUBLIC cotreg_nn cotreg_autograd cotreg_geometry cotreg_common cotreg_flags)

# Neighbour-limit calibration command (docs/kpconv.md).
add_executable(cotreg_kpconv_calibrate tools/calibrate_neighbors.cc)
target_link_libraries(cotreg_kpconv_calibrate PRIVATE cotreg_kpconv cotreg_io CLI11::CLI11)

# Benchmarks (make bench; scripts/bench_kpconv.sh runs them next to the PyTorch peer).
cotreg_add_bench(kpconv_bench SOURCES bench/kpconv_bench.cc LIBS cotreg_kpconv)
cotreg_add_bench(kpconv_backbone_bench SOURCES bench/backbone_bench.cc LIBS cotreg_kpconv cotreg_io CLI11::CLI11)
