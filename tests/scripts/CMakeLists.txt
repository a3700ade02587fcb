cotreg_add_tests(scripts_tests
  SOURCES mutations_test.cc
  LIBS cotreg_io nlohmann_json::nlohmann_json)
