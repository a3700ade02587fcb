cotreg_add_tests(eval_tests
  SOURCES
    eval_table_test.cc
    eval_report_test.cc
    eval_experiment_test.cc
  LIBS cotreg_eval cotreg_io)
