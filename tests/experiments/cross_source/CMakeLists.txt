cotreg_add_tests(experiment_cross_source_tests
  SOURCES csr_test.cc csr_table_test.cc
  LIBS cotreg_exp_cross_source cotreg_io)
