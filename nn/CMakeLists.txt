# Layers, attention, optimisers and checkpoints on top of autograd/.
add_library(cotreg_nn
  init.cc
  layers.cc
  attention.cc
  optim.cc
  checkpoint.cc
  average.cc
)
target_link_libraries(cotreg_nn PUBLIC cotreg_autograd cotreg_io cereal::cereal)

cotreg_add_bench(nn_bench SOURCES bench/nn_bench.cc LIBS cotreg_nn cotreg_blas)
