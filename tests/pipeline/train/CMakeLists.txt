cotreg_add_tests(train_data_tests
  SOURCES
    crop_pairs_test.cc
    supervision_test.cc
  LIBS cotreg_train_data cotreg_io)
cotreg_add_tests(trainer_tests
  SOURCES
    trainer_test.cc
    validation_test.cc
    train_plot_test.cc
    crop_set_test.cc
  LIBS cotreg_trainer)
