# autograd/: filled by its issue.
