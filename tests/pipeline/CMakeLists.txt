# tests for pipeline/
