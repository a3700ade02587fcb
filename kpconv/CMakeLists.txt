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
target_link_libraries(cotreg_kpconv PUBLIC cotreg_autograd cotreg_geometry cotreg_common cotreg_flags)
