# experiments/ot_study: the OT-gradient study of issue 7 (convergence, gradients, cost of the
# coupled OT layer on a trained model's real problems): build/experiment_ot_study.
add_library(cotreg_ot_study
  ot_problem.cc
  ot_grad.cc
  convergence.cc
  items.cc
  study_report.cc)
# The link order here once mattered (Ceres' Eigen copies vs ours, an aligned-load fault in
# coupled_ot_backward); the global EIGEN_MAX_ALIGN_BYTES=16 cap in CMakeLists.txt makes any order
# safe. See docs/decisions.md ("Build and errors").
target_link_libraries(cotreg_ot_study PUBLIC cotreg_ot cotreg_model cotreg_io cotreg_experiment cotreg_flags
  nlohmann_json::nlohmann_json)

cotreg_add_experiment(ot-study SOURCES ot_study.cc LIBS cotreg_ot_study cotreg_ot)
