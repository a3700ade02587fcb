cotreg_add_tests(nn_tests
  SOURCES
    parity_test.cc
    layers_test.cc
    attention_test.cc
    optim_test.cc
    checkpoint_test.cc
    average_test.cc
  LIBS cotreg_nn)
