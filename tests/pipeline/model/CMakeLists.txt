cotreg_add_tests(model_tests
  SOURCES
    losses_test.cc
    overlap_attention_test.cc
    patches_test.cc
    config_json_test.cc
    cotreg_test.cc
    model_io_test.cc
    rotation_search_test.cc
    register_learned_test.cc
  LIBS cotreg_model cotreg_io cotreg_metrics)
