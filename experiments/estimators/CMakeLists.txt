# experiments/estimators (issue 7): RANSAC-50k vs weighted SVD, RR and time per pair, the paper's Table 2.
# Run: build/experiment_estimators (or the target run_experiment_estimators).
add_executable(experiment_estimators estimators.cc)
target_link_libraries(experiment_estimators PRIVATE cotreg_eval cotreg_io cotreg_flags)
add_custom_target(run_experiment_estimators
  COMMAND ${CMAKE_COMMAND} -E env OMP_WAIT_POLICY=PASSIVE $<TARGET_FILE:experiment_estimators>
  DEPENDS experiment_estimators WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} USES_TERMINAL)
