# tests for common/
cotreg_add_tests(common_tests
  SOURCES
    parallel_test.cc
    memory_test.cc
  LIBS cotreg_common)
