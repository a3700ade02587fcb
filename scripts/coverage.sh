#!/bin/bash
# Line coverage of the library by the test suite (gcc --coverage, gcov's JSON): builds BUILD_DIR
# with --coverage (benchmarks off), runs the whole ctest suite, then prints the lines of each
# source under common/ autograd/ nn/ kpconv/ ot/ pipeline/ experiments/ that no test ran, a
# line per file with its share, and the total. A template's line counts as run when any
# instantiation ran it. Never in CI: the build takes ~20 min and the suite ~17 min on one core.
# Usage: scripts/coverage.sh [BUILD_DIR] [OUT_FILE]   defaults: build-cov, BUILD_DIR/coverage.txt
# env: JOBS (build jobs, 2), SKIP_BUILD=1 (reuse the build and its .gcda counts: only report).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=$(realpath -m "${1:-$ROOT/build-cov}")
OUT=${2:-$BUILD/coverage.txt}
if [ -z "${SKIP_BUILD:-}" ]; then
  cmake -S "$ROOT" -B "$BUILD" -DCMAKE_CXX_FLAGS=--coverage -DCOTREG_BUILD_BENCH=OFF -DCOTREG_CLI_TEST_TIMEOUT=3600 \
      > "$BUILD.cmake.log"
  cmake --build "$BUILD" -j "${JOBS:-2}" > "$BUILD.build.log"
  find "$BUILD" -name '*.gcda' -delete
  # --timeout: the instrumented build is slow (the matching ~200x); the CLI tests get 3600 s above.
  (cd "$BUILD" && OMP_WAIT_POLICY=PASSIVE ctest -j "${JOBS:-2}" --timeout 3600 > "$BUILD.ctest.log") || {
    tail -20 "$BUILD.ctest.log"; echo "coverage.sh: the suite failed" >&2; exit 1; }
fi
/usr/bin/python3 - "$ROOT" "$BUILD" > "$OUT" <<'PY'
import collections, json, os, subprocess, sys
root, build = sys.argv[1:3]
lines = collections.defaultdict(dict)  # source -> line -> max count over objects and instantiations
for d, _, files in os.walk(build):
    gcdas = [f for f in files if f.endswith(".gcda")]
    if not gcdas or "/tests/" in d + "/":
        continue
    out = subprocess.run(["gcov", "-j", "-t", "-o", d] + [os.path.join(d, f) for f in gcdas],
                         capture_output=True, text=True).stdout
    for chunk in out.splitlines():
        if not chunk.strip():
            continue
        for f in json.loads(chunk)["files"]:
            path = os.path.realpath(f["file"])
            rel = os.path.relpath(path, root)
            if rel.startswith("..") or rel.startswith("tests/") or rel.startswith("fuzz/"):
                continue
            for l in f["lines"]:
                n = l["line_number"]
                lines[rel][n] = max(lines[rel].get(n, 0), l["count"])
total = sum(len(v) for v in lines.values())
run = sum(1 for v in lines.values() for c in v.values() if c > 0)
rows = []
for rel in sorted(lines):
    miss = sorted(n for n, c in lines[rel].items() if c == 0)
    rows.append((len(miss), rel, len(lines[rel]), miss))
print("total: %d of %d lines run (%.1f %%) in %d files" % (run, total, 100.0 * run / max(1, total), len(lines)))
print()
for nmiss, rel, n, _ in sorted(rows, reverse=True):
    if nmiss:
        print("%5d of %5d never run  %5.1f %%  %s" % (nmiss, n, 100.0 * (n - nmiss) / n, rel))
print()
for nmiss, rel, n, miss in sorted(rows, key=lambda r: r[1]):
    if not nmiss:
        continue
    text = open(os.path.join(root, rel), errors="replace").read().split("\n")
    print("== %s" % rel)
    for k in miss:
        print("  %5d: %s" % (k, text[k - 1].rstrip()[:140] if k <= len(text) else ""))
PY
head -1 "$OUT"
echo "coverage.sh: per-file table and never-run lines in $OUT"
