# experiments/ablation: the paper's Table 5 (PE / OS / PM / SM) on the 3DMatch pairs:
# build/experiment_ablation; train_pe.sh trains the matched PE on / off pair, run.sh runs it all.
cotreg_add_experiment(ablation SOURCES ablation.cc LIBS cotreg_ot_study cotreg_ot)
target_compile_definitions(experiment_ablation PRIVATE COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
