# experiments/ot_study: the OT-gradient study of issue 7 (convergence, gradients, cost of the
# coupled OT layer on a trained model's real problems): build/experiment_ot_study.
add_library(cotreg_ot_study
  ot_problem.cc
  ot_grad.cc
  items.cc
  study_report.cc)
# cotreg_ot is named before cotreg_experiment on purpose: the experiment framework pulls objects
# of the static libceres.a (built without -march=native) into the link, and whichever archive
# comes first supplies the shared Eigen template instantiations. With Ceres first, Eigen's
# allocations in ot/ lose their 64-byte alignment and the AVX-512 aligned loads of the backward
# fault (seen as a segfault in coupled_ot_backward). See docs/decisions.md.
target_link_libraries(cotreg_ot_study PUBLIC cotreg_ot cotreg_model cotreg_io cotreg_experiment cotreg_flags
  nlohmann_json::nlohmann_json)

cotreg_add_experiment(ot-study SOURCES ot_study.cc LIBS cotreg_ot_study cotreg_ot)
