# kpconv/: filled by its issue.
