# experiments/estimators (issue 7): RANSAC-50k vs weighted SVD, RR and time per pair, the paper's
# Table 2 (build/experiment_estimators).
cotreg_add_experiment(estimators SOURCES estimators.cc LIBS cotreg_eval)
