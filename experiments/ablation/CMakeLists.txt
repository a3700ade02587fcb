# experiments/ablation: the paper's Table 5 (PE / OS / PM / SM) on the 3DMatch pairs:
# build/experiment_ablation; train_pe.sh trains the matched PE on / off pair, run.sh runs it all.
# The table / summary / figure code is a library so tests/experiments/ablation can check it.
add_library(cotreg_exp_ablation ablation_table.cc)
target_link_libraries(cotreg_exp_ablation PUBLIC cotreg_metrics cotreg_io cotreg_flags nlohmann_json::nlohmann_json)
add_library(cotreg_exp_ablation_pair ablation_pair.cc)
target_link_libraries(cotreg_exp_ablation_pair PUBLIC cotreg_exp_ablation cotreg_model cotreg_metrics cotreg_io nlohmann_json::nlohmann_json)
cotreg_add_experiment(ablation SOURCES ablation.cc LIBS cotreg_exp_ablation cotreg_exp_ablation_pair cotreg_ot_study cotreg_ot)
target_compile_definitions(experiment_ablation PRIVATE COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
