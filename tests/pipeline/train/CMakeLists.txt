cotreg_add_tests(train_data_tests
  SOURCES
    crop_pairs_test.cc
    supervision_test.cc
  LIBS cotreg_train_data cotreg_io)
