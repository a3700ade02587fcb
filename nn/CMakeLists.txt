# nn/: filled by its issue.
