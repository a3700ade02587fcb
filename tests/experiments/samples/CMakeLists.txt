cotreg_add_tests(experiment_samples_tests
  SOURCES samples_figures_test.cc
  LIBS cotreg_exp_samples)
