cotreg_add_tests(experiment_ablation_tests
  SOURCES ablation_table_test.cc
  LIBS cotreg_exp_ablation)
