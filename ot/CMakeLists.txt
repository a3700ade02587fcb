# ot/: filled by its issue.
