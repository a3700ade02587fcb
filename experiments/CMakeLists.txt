# experiments/: filled by its issue.
add_subdirectory(samples)
add_subdirectory(estimators)
