# Tests of experiments/: one gtest binary per experiment, tests/experiments/<name>/CMakeLists.txt
# (picked up automatically, like experiments/*/CMakeLists.txt).
file(GLOB cotreg_experiment_test_dirs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(f ${cotreg_experiment_test_dirs})
  get_filename_component(d ${f} DIRECTORY)
  add_subdirectory(${d})
endforeach()
