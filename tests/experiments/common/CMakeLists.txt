cotreg_add_tests(experiment_common_tests
  SOURCES experiment_test.cc
  LIBS cotreg_experiment)
