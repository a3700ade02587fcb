# tests for kpconv/
