# experiments/: filled by its issue.
add_subdirectory(ot_study)
add_subdirectory(ablation)
if(COTREG_BUILD_TESTS AND EXISTS ${CMAKE_SOURCE_DIR}/tests/experiments/CMakeLists.txt)
  add_subdirectory(${CMAKE_SOURCE_DIR}/tests/experiments ${CMAKE_BINARY_DIR}/tests/experiments)
endif()
