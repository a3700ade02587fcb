# experiments/samples (issue 7): IR / FMR / RR vs #samples, the paper's Table 1 (build/experiment_samples).
# Its figures' data is a library so tests/experiments/samples can check it.
add_library(cotreg_exp_samples samples_figures.cc)
target_link_libraries(cotreg_exp_samples PUBLIC cotreg_eval cotreg_io cotreg_flags)
cotreg_add_experiment(samples SOURCES samples.cc LIBS cotreg_exp_samples cotreg_eval)
