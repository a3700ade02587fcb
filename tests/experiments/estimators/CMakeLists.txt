cotreg_add_tests(experiment_estimators_tests
  SOURCES estimators_figures_test.cc
  LIBS cotreg_exp_estimators)
