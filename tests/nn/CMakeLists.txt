# tests for nn/
