# tests for autograd/
