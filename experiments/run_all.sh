#!/usr/bin/env bash
# Runs every experiment binary present in the build folder (build/experiment_*) at small scale,
# one after the other, with the same --data. Extra arguments go to every experiment.
# Usage: experiments/run_all.sh [BUILD_DIR] [--data DIR] [more flags...]
# (`make experiments` builds the target experiments_build, then calls this.)
set -uo pipefail
build="${1:-build}"
shift || true
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
shopt -s nullglob
bins=()
for b in "$build"/experiment_*; do [[ "$b" == *_tests ]] || bins+=("$b"); done
if [[ ${#bins[@]} -eq 0 ]]; then
  echo "run_all: no experiment binaries in $build (build the target experiments_build first)" >&2
  exit 1
fi
failed=()
for b in "${bins[@]}"; do
  [[ -x "$b" ]] || continue
  echo "=== $(basename "$b") $*"
  start=$(date +%s)
  if ! "$b" "$@"; then failed+=("$(basename "$b")"); fi
  echo "=== $(basename "$b"): $(( $(date +%s) - start )) s"
done
if [[ ${#failed[@]} -gt 0 ]]; then
  echo "run_all: failed: ${failed[*]}" >&2
  exit 1
fi
echo "run_all: ${#bins[@]} experiment(s) done; results in experiments/results/"
