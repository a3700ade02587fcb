cotreg_add_tests(nn_tests
  SOURCES
    parity_test.cc
  LIBS cotreg_nn)
