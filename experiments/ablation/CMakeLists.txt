# experiments/ablation: the paper's Table 5 (PE / OS / PM / SM) on the 3DMatch pairs. Target `ablation`;
# train_pe.sh trains the matched PE on / off pair.
add_executable(ablation ablation.cc)
target_link_libraries(ablation PRIVATE cotreg_ot_study cotreg_model cotreg_metrics cotreg_io cotreg_flags CLI11::CLI11
  nlohmann_json::nlohmann_json)
target_compile_definitions(ablation PRIVATE COTREG_DATA_DIR="${COTREG_DATA_DIR}" COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
