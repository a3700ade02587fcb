# experiments/samples (issue 7): IR / FMR / RR vs #samples, the paper's Table 1.
# Run: build/experiment_samples (or the target run_experiment_samples).
add_executable(experiment_samples samples.cc)
target_link_libraries(experiment_samples PRIVATE cotreg_eval cotreg_io cotreg_flags)
add_custom_target(run_experiment_samples
  COMMAND ${CMAKE_COMMAND} -E env OMP_WAIT_POLICY=PASSIVE $<TARGET_FILE:experiment_samples>
  DEPENDS experiment_samples WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} USES_TERMINAL)
