# experiments/ (issue 7): one binary per paper table, build/experiment_<name>, all sharing the
# framework in common/ (results folder, resume, run.json, plots). `make experiments` builds the
# target `experiments_build` and runs experiments/run_all.sh, which runs every
# build/experiment_* at small scale.
#
# Each experiment lives in experiments/<name>/ with its own CMakeLists.txt (picked up below, so
# adding an experiment touches no shared file) calling
#   cotreg_add_experiment(<name> SOURCES main.cc ... [LIBS lib ...])
# Its tests go to tests/experiments/<name>/CMakeLists.txt (also picked up automatically).

# The registration/report helpers of the CLI (cotreg_cli, pipeline/cli/cli_common.cc) are linked
# in, so experiments call the same code `cotreg eval` runs instead of shelling out to it.
add_library(cotreg_experiment common/experiment.cc)
target_link_libraries(cotreg_experiment PUBLIC cotreg_cli cotreg_model cotreg_registration cotreg_metrics cotreg_io
  cotreg_flags CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(cotreg_experiment PRIVATE
  COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}" COTREG_DATA_DIR="${COTREG_DATA_DIR}")

add_custom_target(experiments_build)

# cotreg_add_experiment(<name> SOURCES ... [LIBS ...]): builds build/experiment_<name>.
function(cotreg_add_experiment name)
  cmake_parse_arguments(X "" "" "SOURCES;LIBS" ${ARGN})
  string(REPLACE "-" "_" target "experiment_${name}")
  add_executable(${target} ${X_SOURCES})
  target_link_libraries(${target} PRIVATE ${X_LIBS} cotreg_experiment cotreg_flags)
  add_dependencies(experiments_build ${target})
endfunction()

file(GLOB cotreg_experiment_dirs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(f ${cotreg_experiment_dirs})
  get_filename_component(d ${f} DIRECTORY)
  add_subdirectory(${d})
endforeach()

if(COTREG_BUILD_TESTS AND EXISTS ${CMAKE_SOURCE_DIR}/tests/experiments/CMakeLists.txt)
  add_subdirectory(${CMAKE_SOURCE_DIR}/tests/experiments ${CMAKE_BINARY_DIR}/tests/experiments)
endif()
