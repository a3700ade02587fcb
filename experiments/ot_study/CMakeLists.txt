# experiments/ot_study: the OT-gradient study of issue 7 (convergence, gradients, cost of the
# coupled OT layer on a trained model's real problems). Target `ot_study`.
add_library(cotreg_ot_study
  ot_problem.cc
  ot_grad.cc
  records.cc
  study_report.cc)
target_link_libraries(cotreg_ot_study PUBLIC cotreg_model cotreg_ot cotreg_io cotreg_flags nlohmann_json::nlohmann_json)
target_compile_definitions(cotreg_ot_study PRIVATE COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(ot_study ot_study.cc)
target_link_libraries(ot_study PRIVATE cotreg_ot_study cotreg_model cotreg_io cotreg_flags CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(ot_study PRIVATE COTREG_DATA_DIR="${COTREG_DATA_DIR}" COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
