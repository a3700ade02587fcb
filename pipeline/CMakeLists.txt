# pipeline/: filled by its issue.
