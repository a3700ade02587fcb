#!/bin/bash
# CLI test: the test-time rotation search stored in a model file (`cotreg retune
# --rotation-search`) is what `register` runs when --rotation-search is not given, and an explicit
# flag wins. On the real 3DMatch pair 6 -> 0 with the small shipped model (73 forward passes for
# the plane search: ~15 s on one core).
# Usage: stored_rotation_search_test.sh COTREG_BIN SOURCE_DIR DATA_DIR WORK_DIR
set -euo pipefail
BIN=$1 SRC=$2 DATA=$3 WORK=$4
FRAG=$DATA/3dmatch/fragments/7-scenes-redkitchen
MODEL=$SRC/models/cotreg-cpu-small-v1t.bin
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }
export OMP_WAIT_POLICY=PASSIVE

# retune needs something to change, and refuses an unknown search without writing the output
if "$BIN" retune "$MODEL" --out "$WORK/none.bin" 2> "$WORK/err.txt"; then fail "retune with nothing to change succeeded"; fi
grep -q "nothing to change" "$WORK/err.txt" || fail "retune error does not say why: $(cat "$WORK/err.txt")"
if "$BIN" retune "$MODEL" --rotation-search spin --out "$WORK/bad.bin" 2> /dev/null; then fail "retune accepted 'spin'"; fi
[ ! -e "$WORK/bad.bin" ] || fail "a refused retune wrote its output"

"$BIN" retune "$MODEL" --rotation-search plane --out "$WORK/plane.bin" > /dev/null
reg() { "$BIN" register "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" --threads 1 --json "$@"; }

reg --model "$MODEL" > "$WORK/plain.txt"
grep -q '"rotation_search":"none"' "$WORK/plain.txt" || fail "the plain model did not run one pass"

reg --model "$WORK/plane.bin" > "$WORK/stored.txt"
grep -q "rotation search plane (the model file's setting)" "$WORK/stored.txt" || fail "stored search not reported: $(head -1 "$WORK/stored.txt")"
grep -q '"rotation_search":"plane"' "$WORK/stored.txt" || fail "the stored plane search did not run"

reg --model "$WORK/plane.bin" --rotation-search none > "$WORK/explicit.txt"
grep -q '"rotation_search":"none"' "$WORK/explicit.txt" || fail "--rotation-search none did not override the model file"
# One pass with the retuned file is the plain model's pass: the same pose.
[ "$(grep -A4 '^T (source' "$WORK/plain.txt")" = "$(grep -A4 '^T (source' "$WORK/explicit.txt")" ] ||
  fail "--rotation-search none on the retuned file gave another pose than the plain model"
# The search's match time is that of many passes.
match_time() { sed -n 's/.*"match":\([0-9.e+-]*\).*/\1/p' "$1" | tail -1; }
awk -v a="$(match_time "$WORK/stored.txt")" -v b="$(match_time "$WORK/plain.txt")" \
  'BEGIN { exit !(a > 10 * b) }' || fail "the stored search took no longer than one pass"
rm -rf "$WORK"
echo "ok"
