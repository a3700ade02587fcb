# experiments/: filled by its issue.
