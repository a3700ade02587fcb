# experiments/: filled by its issue.
add_subdirectory(ot_study)
add_subdirectory(ablation)
