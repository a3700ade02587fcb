# experiments/estimators (issue 7): RANSAC-50k vs weighted SVD, RR and time per pair, the paper's
# Table 2 (build/experiment_estimators). Its figures' data is a library so
# tests/experiments/estimators can check it.
add_library(cotreg_exp_estimators estimators_figures.cc)
target_link_libraries(cotreg_exp_estimators PUBLIC cotreg_eval cotreg_io cotreg_flags)
cotreg_add_experiment(estimators SOURCES estimators.cc LIBS cotreg_exp_estimators cotreg_eval)
