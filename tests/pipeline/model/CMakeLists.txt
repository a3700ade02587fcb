cotreg_add_tests(model_tests
  SOURCES
    losses_test.cc
  LIBS cotreg_model cotreg_autograd)
