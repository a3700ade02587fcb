# tests for ot/
