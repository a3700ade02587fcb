# experiments/samples (issue 7): IR / FMR / RR vs #samples, the paper's Table 1 (build/experiment_samples).
cotreg_add_experiment(samples SOURCES samples.cc LIBS cotreg_eval)
