#!/bin/bash
# CLI test: bad input to `cotreg register` ends with a non-zero exit and an error that names the
# file and the problem (NaN in a cloud, an empty cloud (also through the stored plane search), a
# missing file, a truncated model, a non-rigid ground truth, a coordinate beyond the voxel grid), a
# learned-path flag without --model is refused instead of silently ignored, and a write past
# `ulimit -f` is an error rather than a kill by SIGXFSZ. Nothing here runs
# the network; a few seconds.
# Usage: bad_input_test.sh COTREG_BIN SOURCE_DIR DATA_DIR WORK_DIR
set -euo pipefail
BIN=$1 SRC=$2 DATA=$3 WORK=$4
TGT=$DATA/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_0.ds025.ply
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }
export OMP_WAIT_POLICY=PASSIVE

header='ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n'
printf "${header}0 0 0\nnan 1 2\n1 1 1\n" 3 > "$WORK/nan.ply"
printf "$header" 0 > "$WORK/empty.ply"
printf "${header}0 0 0\n1 1 1\n3e35 1 2\n0 1 0\n" 4 > "$WORK/far.ply"
head -c 1000 "$SRC/models/cotreg-cpu-small-v1t.bin" > "$WORK/truncated.bin"
printf '2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n' > "$WORK/scaled_gt.txt"

# expect_error WHAT PATTERN... -- ARGS: register must fail, its stderr must match every PATTERN
expect_error() {
  local what=$1; shift
  local patterns=()
  while [ "$1" != "--" ]; do patterns+=("$1"); shift; done
  shift
  if "$BIN" register "$@" > "$WORK/out.txt" 2> "$WORK/err.txt"; then fail "$what: exit 0"; fi
  for p in "${patterns[@]}"; do
    grep -qF -- "$p" "$WORK/err.txt" || fail "$what: error lacks '$p': $(cat "$WORK/err.txt")"
  done
}
expect_error "NaN in the source" "$WORK/nan.ply" "NaN" -- "$WORK/nan.ply" "$TGT"
expect_error "empty source" "$WORK/empty.ply" "0 points" -- "$WORK/empty.ply" "$TGT"
expect_error "missing source" "$WORK/missing.ply" "cannot open" -- "$WORK/missing.ply" "$TGT"
expect_error "truncated model" "$WORK/truncated.bin" "truncated" -- "$TGT" "$TGT" --model "$WORK/truncated.bin"
expect_error "--samples without --model" "--samples" "needs --model" -- "$TGT" "$TGT" --samples 100
expect_error "--rotation-search without --model" "--rotation-search" "needs --model" -- "$TGT" "$TGT" --rotation-search plane
expect_error "empty source, the shipped model's plane search" "the source cloud has 0 points" -- "$WORK/empty.ply" "$TGT" \
    --model "$SRC/models/cotreg-cpu-wide-v2ts.bin"
expect_error "empty target, one pass" "$WORK/empty.ply" "the target cloud has 0 points" -- "$TGT" "$WORK/empty.ply" \
    --model "$SRC/models/cotreg-cpu-wide-v2ts.bin" --rotation-search none
expect_error "a coordinate beyond the voxel grid (FPFH)" "the target cloud: voxel_subsample" "x coordinates span" -- \
    "$TGT" "$WORK/far.ply" --voxel 0.05
expect_error "a coordinate beyond the voxel grid (model)" "the source cloud: voxel_subsample" "x coordinates span" -- \
    "$WORK/far.ply" "$TGT" --model "$SRC/models/cotreg-cpu-small-v1t.bin"
expect_error "non-rigid ground truth" "$WORK/scaled_gt.txt" "not rigid" -- "$TGT" "$TGT" --voxel 0.1 --gt "$WORK/scaled_gt.txt"
# Checked before the work (a registration can take minutes): the message is the output check's.
expect_error "--out into a missing folder" "--out $WORK/no/such/dir/T.txt: folder $WORK/no/such/dir does not exist" -- \
    "$TGT" "$TGT" --voxel 0.1 --out "$WORK/no/such/dir/T.txt"
# An output that is an input (under another name too) is refused and the input is left as it was
# (a pose written over the source cloud went unnoticed before); so are two outputs on one file.
cp "$TGT" "$WORK/src.ply"
ln -s "$WORK/src.ply" "$WORK/link.ply"
before=$(md5sum < "$WORK/src.ply")
expect_error "--out onto the source" "--out $WORK/src.ply: is the source cloud ($WORK/src.ply)" -- \
    "$WORK/src.ply" "$TGT" --voxel 0.1 --out "$WORK/src.ply"
expect_error "--out onto the source by a link" "--out $WORK/link.ply: is the source cloud ($WORK/./src.ply)" -- \
    "$WORK/./src.ply" "$TGT" --voxel 0.1 --out "$WORK/link.ply"
cp "$SRC/models/cotreg-cpu-small-v1t.bin" "$WORK/m.bin"
expect_error "--save-corr onto the model" "--save-corr $WORK/m.bin: is the --model file" -- \
    "$TGT" "$TGT" --model "$WORK/m.bin" --save-corr "$WORK/m.bin"
cmp -s "$WORK/m.bin" "$SRC/models/cotreg-cpu-small-v1t.bin" || fail "the model file was changed"
[ "$(md5sum < "$WORK/src.ply")" = "$before" ] || fail "the source cloud was changed"
expect_error "--save-corr onto --out" "--save-corr $WORK/T.txt: is also the --out file" -- \
    "$TGT" "$TGT" --voxel 0.1 --out "$WORK/T.txt" --save-corr "$WORK/T.txt"
# Two spellings of one new file are one file; a flag given an empty value is refused, not ignored.
(cd "$WORK" && expect_error "--save-corr onto --out, before either exists" "--save-corr ./T2.txt: is also the --out file (T2.txt)" -- \
    "$TGT" "$TGT" --voxel 0.1 --out T2.txt --save-corr ./T2.txt)
[ ! -e "$WORK/T2.txt" ] || fail "--save-corr onto --out: a file was written"
expect_error "an empty --out" "--out: empty path" -- "$TGT" "$TGT" --voxel 0.1 --out ""
# The FPFH matcher's flags with --model, and --features fpfh with --model, are refused.
expect_error "--top-k with --model" "--top-k is an FPFH option" -- "$TGT" "$TGT" --model "$WORK/m.bin" --top-k 10
expect_error "--no-mutual with --model" "--no-mutual is an FPFH option" -- "$TGT" "$TGT" --model "$WORK/m.bin" --no-mutual
expect_error "--features fpfh with --model" "--features fpfh contradicts --model" -- \
    "$TGT" "$TGT" --model "$WORK/m.bin" --features fpfh
expect_error "--threads beyond the cap" "--threads must be in [0, 1024]" -- "$TGT" "$TGT" --voxel 0.1 --threads 100000
expect_error "a spin step below a degree" "spin_deg must divide 360 and be at least 1 degree" -- \
    "$TGT" "$TGT" --model "$WORK/m.bin" --rotation-search plane --rotation-spin 1e-9
# Under `ulimit -f` (SIGXFSZ at its default, which kills) a write past the limit is an error naming
# the file and the cause, exit 1, and no temporary: cotreg ignores the signal (common/process_init.h).
# Before session 35 the process was killed (status 153, no message, OUT.tmp.PID left behind).
sigign=$(awk '/^SigIgn:/ {print $2}' /proc/self/status)
if (( (16#$sigign >> 24) & 1 )); then fail "SIGXFSZ is ignored in this shell: the ulimit -f check would pass vacuously"; fi
rc=0; (ulimit -f 1; exec "$BIN" convert "$DATA/3dmatch" "$WORK/big_pairs.txt") > /dev/null 2> "$WORK/fsize.err" || rc=$?
[ "$rc" = 1 ] || fail "a write past ulimit -f exited $rc, not 1: $(cat "$WORK/fsize.err")"
grep -qF "$WORK/big_pairs.txt: write failed (File too large)" "$WORK/fsize.err" \
  || fail "a write past ulimit -f: $(cat "$WORK/fsize.err")"
if ls "$WORK" | grep -q "big_pairs.txt.tmp"; then fail "a write past ulimit -f left a temporary: $(ls "$WORK")"; fi
rm -rf "$WORK"
