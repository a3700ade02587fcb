#!/bin/bash
# CLI test: every subcommand end to end through the `cotreg` executable on real data, and the
# files one writes read by the next: register (FPFH, --gt, --out, --save-corr, --refine icp)
# -> ransac on the saved correspondences; convert -> eval of the pair list = eval of the dataset;
# eval --table and its resume;
# crops -> eval of the crop list; train (a tiny config, 1 step, --resume to 2; a second run refused without
# --resume, --fresh starts over) -> register --model with the
# result -> retune; demo with a one-pass model. The library under each is tested in the gtest
# binaries; this checks the wiring (flags, outputs, exit codes, the summaries' counts). ~5 s on 2 cores (FPFH at 5 cm).
# Usage: workflow_test.sh COTREG_BIN SOURCE_DIR DATA_DIR WORK_DIR
set -euo pipefail
BIN=$1 SRC=$2 DATA=$3 WORK=$4
FRAG=$DATA/3dmatch/fragments/7-scenes-redkitchen
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }
export OMP_WAIT_POLICY=PASSIVE
V="--voxel 0.05"  # FPFH at 5 cm: the wiring is the point, and 4x fewer points (a coverage build is ~200x slower)
# last_json FILE KEY...: a value of the JSON summary (the last line of FILE) by its path of keys
last_json() {
  local f=$1; shift
  tail -n 1 "$f" | /usr/bin/python3 -c 'import json, sys
v = json.loads(sys.stdin.read())
for k in sys.argv[1:]: v = v[int(k)] if isinstance(v, list) else v[k]
print(json.dumps(v))' "$@"
}
# The ground truth of 6 -> 0 from pairs.txt (its 16 values after the 7 leading columns).
awk '$2 == 0 && $3 == 6 { for (i = 8; i <= 23; i++) printf "%s%s", $i, (i % 4 == 3 ? "\n" : " ") }' \
    "$DATA/3dmatch/pairs.txt" > "$WORK/gt.txt"
[ "$(wc -l < "$WORK/gt.txt")" = 4 ] || fail "could not read the ground truth of 6 -> 0: $(cat "$WORK/gt.txt")"

# register: FPFH + RANSAC + ICP with the ground truth; the pose file, the correspondences.
"$BIN" register "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" --gt "$WORK/gt.txt" --refine icp $V \
    --out "$WORK/T.txt" --save-corr "$WORK/corr.npy" --threads 2 --json > "$WORK/register.txt" \
    || fail "register exited $?: $(tail -3 "$WORK/register.txt")"
[ "$(last_json "$WORK/register.txt" ok)" = true ] || fail "register: not ok: $(tail -1 "$WORK/register.txt")"
[ "$(last_json "$WORK/register.txt" metrics success_rmse20)" = true ] || fail "register: 6 -> 0 not registered"
grep -q "vs ground truth: RRE" "$WORK/register.txt" || fail "register: no ground-truth line in the report"
grep -q "^ICP: " "$WORK/register.txt" || fail "register: no ICP line in the report"
[ "$(wc -l < "$WORK/T.txt")" = 4 ] || fail "register --out: not a 4 x 4: $(cat "$WORK/T.txt")"
n=$(last_json "$WORK/register.txt" matches n)
# A voxel far below the fragments' 2.5 cm spacing: the degenerate-normals warning is told on stderr
# as soon as it is known (before matching, which such a voxel makes slow) and is in the report.
rc=0
"$BIN" register "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" --voxel 0.002 --threads 2 \
    > "$WORK/register_tiny.txt" 2> "$WORK/register_tiny.err" || rc=$?
[ "$rc" = 3 ] || fail "register --voxel 0.002: exit $rc, expected 3 (no pose): $(cat "$WORK/register_tiny.err")"
[ "$(grep -c '^cotreg register: warning: the .* cloud: .* (100 %) have fewer than 3 neighbours' "$WORK/register_tiny.err")" = 2 ] \
    || fail "register --voxel 0.002: no early warning per cloud on stderr: $(cat "$WORK/register_tiny.err")"
grep -q "^warning: the source cloud" "$WORK/register_tiny.txt" || fail "register --voxel 0.002: no warning in the report"

# ransac on the saved correspondences (the peer format): as many rows, a pose near the truth.
"$BIN" ransac "$WORK/corr.npy" --gt "$WORK/gt.txt" --json > "$WORK/ransac.txt" || fail "ransac exited $?"
[ "$(last_json "$WORK/ransac.txt" K)" = "$n" ] || fail "ransac read $(last_json "$WORK/ransac.txt" K) rows, register saved $n"
/usr/bin/python3 -c 'import json, sys; j = json.loads(open(sys.argv[1]).read().splitlines()[-1]); sys.exit(not (j["rre_deg"] < 5 and j["rte_m"] < 0.2))' \
    "$WORK/ransac.txt" || fail "ransac: far from the truth: $(tail -1 "$WORK/ransac.txt")"
[ "$(last_json "$WORK/ransac.txt" refit_applied)" = true ] || fail "ransac: no refit by default"
# ransac's flags reach RANSAC: no checker accepts every hypothesis; --no-refit keeps the hypothesis.
"$BIN" ransac "$WORK/corr.npy" --checkers none --max-iterations 200 --json > "$WORK/ransac_none.txt" || fail "ransac --checkers none exited $?"
[ "$(last_json "$WORK/ransac_none.txt" valid_hypotheses)" = 200 ] || fail "ransac --checkers none: $(tail -1 "$WORK/ransac_none.txt")"
"$BIN" ransac "$WORK/corr.npy" --no-refit --json > "$WORK/ransac_norefit.txt" || fail "ransac --no-refit exited $?"
[ "$(last_json "$WORK/ransac_norefit.txt" refit_applied)" = false ] || fail "ransac --no-refit: refit applied"
# No pose is exit 3, with the summary still printed (ransac: no inlier at 1e-9 m; register: its one
# hypothesis fails the checkers).
rc=0; "$BIN" ransac "$WORK/corr.npy" --distance 1e-9 --max-iterations 50 --json > "$WORK/ransac_none_ok.txt" || rc=$?
[ "$rc" = 3 ] || fail "ransac without a pose exited $rc, not 3"
[ "$(last_json "$WORK/ransac_none_ok.txt" corr_inliers)" = 0 ] || fail "ransac without a pose: $(tail -1 "$WORK/ransac_none_ok.txt")"
rc=0; "$BIN" register "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" $V --max-iterations 1 --json \
    > "$WORK/register_nopose.txt" 2> /dev/null || rc=$?
[ "$rc" = 3 ] || fail "register without a pose exited $rc, not 3"
[ "$(last_json "$WORK/register_nopose.txt" ok)" = false ] || fail "register without a pose: $(tail -1 "$WORK/register_nopose.txt")"
# A correspondence file that is not K x 6 is refused, naming it.
/usr/bin/python3 - "$WORK/k5.npy" <<'PY'
import struct, sys
h = "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 5), }"
h += " " * (63 - (10 + len(h)) % 64) + "\n"
open(sys.argv[1], "wb").write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode() + struct.pack("<15f", *range(15)))
PY
if "$BIN" ransac "$WORK/k5.npy" > /dev/null 2> "$WORK/k5.err"; then fail "ransac accepted a K x 5 array"; fi
grep -q "k5.npy: expected a K x 6 array" "$WORK/k5.err" || fail "ransac K x 5: $(cat "$WORK/k5.err")"

# convert the dataset to a pair list; eval of the list gives the dataset's poses (first 2 pairs).
"$BIN" convert "$DATA/3dmatch" "$WORK/pairs.txt" > "$WORK/convert.txt" || fail "convert exited $?"
[ "$(grep -vc '^#' "$WORK/pairs.txt")" = 5 ] || fail "convert: expected 5 pairs: $(cat "$WORK/pairs.txt")"
# ... but never over a file the dataset reads: its own list (read-only data is no protection for root).
if "$BIN" convert "$WORK/pairs.txt" "$WORK/pairs.txt" > /dev/null 2> "$WORK/convert_self.err"; then
  fail "convert onto its own pair list: exit 0"; fi
grep -qF "convert OUT $WORK/pairs.txt: is a file of the dataset" "$WORK/convert_self.err" || fail "convert self: $(cat "$WORK/convert_self.err")"
[ "$(grep -vc '^#' "$WORK/pairs.txt")" = 5 ] || fail "convert self: the list changed"
# A dataset given by a relative path: the list's paths are rebased onto the list's folder, so it
# reads from any working directory.
mkdir -p "$WORK/lists"
(cd "$DATA/.." && "$BIN" convert "$(basename "$DATA")/3dmatch" "$WORK/lists/rel_pairs.txt" > /dev/null) || fail "convert (relative) exited $?"
"$BIN" eval "$WORK/lists/rel_pairs.txt" --limit 1 $V --threads 2 --json --out "$WORK/eval_rel" > "$WORK/eval_rel.txt" 2>&1 \
    || fail "eval of a list converted from a relative path exited $?: $(tail -3 "$WORK/eval_rel.txt")"
"$BIN" eval "$DATA/3dmatch" --limit 2 $V --threads 2 --json --out "$WORK/eval_ds" --save-corr-dir "$WORK/eval_corr" \
    > "$WORK/eval_ds.txt" || fail "eval (dataset) exited $?"
for k in 0 1; do
  "$BIN" ransac "$WORK/eval_corr/pair_$k.npy" > /dev/null || fail "eval --save-corr-dir: pair_$k.npy missing or unreadable"
done
"$BIN" eval "$WORK/pairs.txt" --limit 2 $V --threads 2 --json --out "$WORK/eval_list" > "$WORK/eval_list.txt" || fail "eval (list) exited $?"
for f in results.json results.md; do
  [ -s "$WORK/eval_ds/$f" ] || fail "eval: no $f"
done
# Both record the invocation, shell-quoted.
CMD="$BIN eval $DATA/3dmatch --limit 2 $V --threads 2 --json --out $WORK/eval_ds --save-corr-dir $WORK/eval_corr"
grep -qF "Command: \`$CMD\`" "$WORK/eval_ds/results.md" || fail "eval: results.md does not record the command"
/usr/bin/python3 -c 'import json, sys; sys.exit(json.load(open(sys.argv[1]))["command"] != sys.argv[2])' "$WORK/eval_ds/results.json" "$CMD" \
    || fail "eval: results.json does not record the command"
# A 3DMatch dataset's summary has the official recall (gt.info) and FMR.
/usr/bin/python3 -c 'import json, sys; s = json.loads(open(sys.argv[1]).read().splitlines()[-1]); sys.exit(not ("rr_official" in s and "fmr" in s and s["rr_counted"] >= 1))' \
    "$WORK/eval_ds.txt" || fail "eval (dataset): no official recall in the summary: $(tail -1 "$WORK/eval_ds.txt")"
/usr/bin/python3 - "$WORK/eval_ds/results.json" "$WORK/eval_list/results.json" <<'PY' || fail "eval: the pair list's poses differ from the dataset's"
import json, sys
a, b = (json.load(open(p))["pairs"] for p in sys.argv[1:])
assert len(a) == len(b) == 2, (len(a), len(b))
for x, y in zip(a, b):
    assert x["T"] == y["T"], (x["T"], y["T"])
    assert x["metrics"]["rmse_m"] == y["metrics"]["rmse_m"]
    assert "success_rr" in x["metrics"] and "success_rr" not in y["metrics"]  # gt.info only in the dataset
PY

# eval --table with a one-pass model and FPFH on the first pair; a rerun resumes (same table).
"$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --model "$SRC/models/cotreg-cpu-small-v1t.bin" --matchers cot \
    --threads 2 --out "$WORK/table" > "$WORK/table.txt" || fail "eval --table exited $?: $(tail -3 "$WORK/table.txt")"
for f in table.md table.json pairs.jsonl; do
  [ -s "$WORK/table/$f" ] || fail "eval --table: no $f"
done
grep -q "COTReg .* (ours, COT)" "$WORK/table/table.md" || fail "eval --table: no COT row"
grep -q "FPFH" "$WORK/table/table.md" || fail "eval --table: no FPFH row"
cp "$WORK/table/table.json" "$WORK/table_first.json"
"$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --model "$SRC/models/cotreg-cpu-small-v1t.bin" --matchers cot \
    --threads 2 --out "$WORK/table" > "$WORK/table2.txt" || fail "eval --table (resumed) exited $?"
/usr/bin/python3 - "$WORK/table_first.json" "$WORK/table/table.json" <<'PY' || fail "eval --table: the resumed table differs"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
assert a == b  # every figure, times included, re-read from pairs.jsonl
PY
# --json: the last line of stdout is table.json's object (it printed none before session 35).
"$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --model "$SRC/models/cotreg-cpu-small-v1t.bin" --matchers cot \
    --threads 2 --json --out "$WORK/table" > "$WORK/table_json.txt" || fail "eval --table --json (resumed) exited $?"
tail -n 1 "$WORK/table_json.txt" | /usr/bin/python3 -c 'import json, sys; sys.exit(json.loads(sys.stdin.read()) != json.load(open(sys.argv[1])))' \
    "$WORK/table/table.json" || fail "eval --table --json: the last line is not table.json: $(tail -1 "$WORK/table_json.txt")"
# Without --model the table is the FPFH row, whose RANSAC runs at --corr-distance as every row's
# does (refused as "a learned-path option" before session 35).
"$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --corr-distance 0.1 --samples-list 1000 --estimators ransac \
    --threads 2 --json --out "$WORK/table_fpfh" > "$WORK/table_fpfh.txt" 2>&1 \
  || fail "eval --table --corr-distance without --model exited $?: $(tail -3 "$WORK/table_fpfh.txt")"
grep -q "RANSAC-50k: 10 cm inlier distance" "$WORK/table_fpfh/table.md" || fail "eval --table: the FPFH row not at --corr-distance: $(cat "$WORK/table_fpfh/table.md")"
/usr/bin/python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); sys.exit(json.dumps(j).find("\"distance_m\": 0.1") < 0)' \
    "$WORK/table_fpfh/table.json" || fail "eval --table: table.json does not record the 10 cm distance"
# The OT solvers as run are part of the resume identity: another --ot-override is refused unless --fresh.
OVR='{"coarse_ot": {"eps": 0.01}}'
if "$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --model "$SRC/models/cotreg-cpu-small-v1t.bin" --matchers cot \
    --ot-override "$OVR" --threads 2 --out "$WORK/table" > /dev/null 2> "$WORK/table_ovr.err"; then
  fail "eval --table resumed a run with other OT settings"
fi
grep -q "another configuration" "$WORK/table_ovr.err" || fail "eval --table, other OT settings: $(cat "$WORK/table_ovr.err")"
"$BIN" eval "$DATA/3dmatch" --table --limit 1 $V --model "$SRC/models/cotreg-cpu-small-v1t.bin" --matchers cot \
    --ot-override "$OVR" --samples-list 5000,250 --seed 3 --fresh --threads 2 --out "$WORK/table" > /dev/null 2>&1 ||
  fail "eval --table --fresh exited $?"
grep -q '"eps":0.01' "$WORK/table/pairs.jsonl" || fail "eval --table --fresh: pairs.jsonl not rewritten with the new settings"
# The command table.md / table.json record is the invocation, shell-quoted: the shell runs it back
# (without --fresh) to the same configuration (it resumes) and the same table.
/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["meta"]["command"])' "$WORK/table/table.json" \
    > "$WORK/table_cmd.txt"
grep -qF -- "--ot-override '$OVR'" "$WORK/table_cmd.txt" || fail "eval --table: recorded command $(cat "$WORK/table_cmd.txt")"
grep -qF -- "Command: \`$(cat "$WORK/table_cmd.txt")\`" "$WORK/table/table.md" || fail "eval --table: table.md lacks the command"
mv "$WORK/table/table.json" "$WORK/table_fresh.json"  # the replay must write it again
(sed 's/ --fresh//' "$WORK/table_cmd.txt"; echo) > "$WORK/table_cmd.sh"
bash "$WORK/table_cmd.sh" > /dev/null 2>&1 || fail "eval --table: the recorded command exited $?: $(cat "$WORK/table_cmd.sh")"
/usr/bin/python3 - "$WORK/table_fresh.json" "$WORK/table/table.json" <<'PY' || fail "eval --table: the recorded command gives another table"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for t in (a, b): del t["meta"]["command"]
assert a["meta"]["samples"] == [5000, 250] and a["meta"]["ransac"]["seed"] == 3, a["meta"]
assert a == b
PY
# The summary counts what the pairs say: 0 -> 0 under a 1 m ground-truth shift registers to the
# identity (KITTI success, RMSE 1 m: no RMSE success); 6 -> 0 with one RANSAC iteration gets no pose;
# a line onto itself gets no pose either (no valid hypothesis), and the identity left in T, which is
# its ground truth, is no success.
# A pair whose cloud is missing is an error: recorded, the others go on, exit 1 (also with --table).
T_SHIFT="1 0 0 1 0 1 0 0 0 0 1 0 0 0 0 1"
awk 'BEGIN { printf "ply\nformat ascii 1.0\nelement vertex 400\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
             for (i = 0; i < 400; i++) printf "%g 0 0\n", i * 0.01 }' > "$WORK/line.ply"
printf '%s %s %s\n%s %s %s\n%s %s %s\n' "$FRAG/cloud_bin_0.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" "$T_SHIFT" \
    "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" "$(tr '\n' ' ' < "$WORK/gt.txt")" \
    "$WORK/line.ply" "$WORK/line.ply" "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1" > "$WORK/counts.txt"
rc=0; "$BIN" eval "$WORK/counts.txt" $V --max-iterations 1 --json --out "$WORK/eval_counts" > "$WORK/eval_counts.txt" || rc=$?
[ "$rc" = 0 ] || fail "eval of the counting list exited $rc"
/usr/bin/python3 - "$WORK/eval_counts.txt" "$WORK/eval_counts/results.json" <<'PY' || fail "eval: the summary does not count the pairs: $(tail -1 "$WORK/eval_counts.txt")"
import json, sys
s = json.loads(open(sys.argv[1]).read().splitlines()[-1])
pairs = json.load(open(sys.argv[2]))["pairs"]
assert [p["ok"] for p in pairs] == [True, False, False], [p["ok"] for p in pairs]
assert pairs[2]["metrics"]["rmse_m"] == 0 and not pairs[2]["metrics"]["success_kitti"], pairs[2]["metrics"]
assert (s["registered"], s["success_kitti"], s["success_rmse20"], s["with_gt"]) == (1, 1, 0, 3), s
PY
grep -q "| 0 | cloud_bin_0.ds025.ply | cloud_bin_0.ds025.ply | ok | .* | no |" "$WORK/eval_counts/results.md" \
    || fail "eval: results.md does not mark the 1 m pair as no RMSE success: $(cat "$WORK/eval_counts/results.md")"
printf '%s %s\n%s %s\n' "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" "$WORK/missing.ply" "$FRAG/cloud_bin_0.ds025.ply" \
    > "$WORK/with_missing.txt"
rc=0; "$BIN" eval "$WORK/with_missing.txt" $V --json --out "$WORK/eval_missing" > "$WORK/eval_missing.txt" 2> /dev/null || rc=$?
[ "$rc" = 1 ] || fail "eval with a missing cloud exited $rc, not 1"
[ "$(last_json "$WORK/eval_missing.txt" errors)" = 1 ] || fail "eval with a missing cloud: $(tail -1 "$WORK/eval_missing.txt")"
[ "$(last_json "$WORK/eval_missing.txt" registered)" = 1 ] || fail "eval with a missing cloud: the good pair did not run"
rc=0; "$BIN" eval "$WORK/with_missing.txt" --table $V --out "$WORK/table_missing" > /dev/null 2>&1 || rc=$?
[ "$rc" = 1 ] || fail "eval --table with a missing cloud exited $rc, not 1"
# eval checks its output folder before the first pair: a file where the folder should be.
touch "$WORK/not_a_folder"
rc=0; "$BIN" eval "$WORK/with_missing.txt" $V --out "$WORK/not_a_folder" > "$WORK/eval_nf.txt" 2> "$WORK/eval_nf.err" || rc=$?
[ "$rc" = 1 ] || fail "eval --out onto a file exited $rc, not 1"
grep -qF -- "--out $WORK/not_a_folder/results.json: folder $WORK/not_a_folder does not exist" "$WORK/eval_nf.err" \
    || fail "eval --out onto a file: $(cat "$WORK/eval_nf.err")"
! grep -q "done" "$WORK/eval_nf.txt" "$WORK/eval_nf.err" || fail "eval --out onto a file: the pairs ran first"
rc=0; "$BIN" eval "$WORK/with_missing.txt" $V --limit -1 > /dev/null 2> "$WORK/eval_lim.err" || rc=$?
[ "$rc" != 0 ] && grep -q -- "--limit" "$WORK/eval_lim.err" || fail "eval --limit -1: rc $rc, $(cat "$WORK/eval_lim.err")"
# A fragment that fails to read stays in the official recall's denominator as a failure: the
# 3dmatch folder with cloud_bin_21 truncated, its first 3 pairs (0-6, 0-34, 6-21, all counted).
ABS_DATA=$(cd "$DATA" && pwd)
mkdir -p "$WORK/dm/fragments"
cp -rs "$ABS_DATA/3dmatch/fragments/7-scenes-redkitchen" "$WORK/dm/fragments/"
cp -rs "$ABS_DATA/3dmatch/gt_subset" "$WORK/dm/"
ln -s "$ABS_DATA/3dmatch/pairs.txt" "$WORK/dm/pairs.txt"
rm "$WORK/dm/fragments/7-scenes-redkitchen/cloud_bin_21.ds025.ply"
head -c 300 "$FRAG/cloud_bin_21.ds025.ply" > "$WORK/dm/fragments/7-scenes-redkitchen/cloud_bin_21.ds025.ply"
rc=0; "$BIN" eval "$WORK/dm" --limit 3 $V --json --out "$WORK/eval_dm" > "$WORK/eval_dm.txt" 2> /dev/null || rc=$?
[ "$rc" = 1 ] || fail "eval with a truncated fragment exited $rc, not 1"
[ "$(last_json "$WORK/eval_dm.txt" errors)" = 1 ] || fail "eval with a truncated fragment: $(tail -1 "$WORK/eval_dm.txt")"
[ "$(last_json "$WORK/eval_dm.txt" rr_counted)" = 3 ] || fail "eval: the errored pair left the recall: $(tail -1 "$WORK/eval_dm.txt")"
[ "$(last_json "$WORK/eval_dm.txt" with_gt)" = 3 ] || fail "eval: the errored pair left with_gt: $(tail -1 "$WORK/eval_dm.txt")"

# crops of a real scan -> a pair list with ground truth that eval reads.
"$BIN" crops "$DATA/single_scans_unposed/sunrgbd_000017_view.ply" --out "$WORK/crops" --per-scan 2 --seed 3 \
    > "$WORK/crops.txt" || fail "crops exited $?"
[ "$(grep -vc '^#' "$WORK/crops/pairs.txt")" = 2 ] || fail "crops: expected 2 pairs: $(cat "$WORK/crops/pairs.txt")"
[ -s "$WORK/crops/crops.json" ] || fail "crops: no manifest"
/usr/bin/python3 - "$WORK/crops/crops.json" <<'PY' || fail "crops: not the documented indoor defaults: $(head -12 "$WORK/crops/crops.json")"
import json, sys
c = json.load(open(sys.argv[1]))["crop"]
assert (c["overlap_min"], c["overlap_max"], c["max_rotation_deg"], c["voxel"], c["split"]) == (0.2, 0.5, 30, 0.025, "any"), c
PY
"$BIN" crops "$DATA/single_scans_unposed/sunrgbd_000017_view.ply" --out "$WORK/crops_h" --per-scan 1 --seed 3 --split horizontal \
    > /dev/null || fail "crops --split horizontal exited $?"
grep -q '"split": "horizontal"' "$WORK/crops_h/crops.json" || fail "crops --split horizontal: $(grep split "$WORK/crops_h/crops.json")"
rc=0; "$BIN" eval "$WORK/crops/pairs.txt" $V --json --out "$WORK/eval_crops" > "$WORK/eval_crops.txt" || rc=$?
[ "$rc" = 0 ] || fail "eval of the crop list exited $rc"
[ "$(last_json "$WORK/eval_crops.txt" pairs)" = 2 ] || fail "eval of the crop list: $(tail -1 "$WORK/eval_crops.txt")"

# train a tiny model one step and resume it to two, register with it, retune it.
cat > "$WORK/tiny.json" <<EOF
{"model": {"preset": "cpu-small", "first_feats": 16, "bottleneck": 32, "num_stages": 3, "neighbor_limits": [24, 24, 24],
           "first_voxel": 0.15, "overlap_radius": 0.2, "pos_radius": 0.2, "neg_radius": 0.6, "patch_k": 16,
           "train_coarse_samples": 8},
 "data_dir": "$DATA", "scans": ["single_scans_unposed/sunrgbd_000017_view.ply"], "crops_per_scan": 2,
 "max_points": 1500, "lr": 1e-3}
EOF
"$BIN" train --config "$WORK/tiny.json" --out "$WORK/train" --max-steps 1 --threads 2 --quiet --json > "$WORK/train.txt" \
    || fail "train exited $?: $(tail -3 "$WORK/train.txt")"
for f in model.bin checkpoint.bin train_log.csv config.json train_curves.png; do
  [ -s "$WORK/train/$f" ] || fail "train: no $f"
done
[ "$(last_json "$WORK/train.txt" steps)" = 1 ] || fail "train: $(tail -1 "$WORK/train.txt")"
# --resume continues the run: one more step, 2 in all (the tiny config's one epoch).
"$BIN" train --config "$WORK/tiny.json" --out "$WORK/train" --resume --max-steps 2 --threads 2 --quiet --json \
    > "$WORK/train_resume.txt" || fail "train --resume exited $?: $(tail -3 "$WORK/train_resume.txt")"
[ "$(last_json "$WORK/train_resume.txt" steps)" = 2 ] || fail "train --resume: $(tail -1 "$WORK/train_resume.txt")"
[ "$(last_json "$WORK/train_resume.txt" steps_this_run)" = 1 ] || fail "train --resume: $(tail -1 "$WORK/train_resume.txt")"
# A folder with a checkpoint is refused without --resume (its checkpoint kept); --fresh starts over.
cp -r "$WORK/train" "$WORK/train_again"
if "$BIN" train --config "$WORK/tiny.json" --out "$WORK/train_again" --max-steps 1 --quiet > /dev/null \
    2> "$WORK/train_again.err"; then fail "train into a folder with a checkpoint: exit 0"; fi
grep -q "pass --resume to continue it, --fresh" "$WORK/train_again.err" || fail "train again: $(cat "$WORK/train_again.err")"
cmp -s "$WORK/train/checkpoint.bin" "$WORK/train_again/checkpoint.bin" || fail "train again: the checkpoint changed"
"$BIN" train --config "$WORK/tiny.json" --out "$WORK/train_again" --fresh --max-steps 1 --quiet --json \
    > "$WORK/train_fresh.txt" || fail "train --fresh exited $?: $(tail -3 "$WORK/train_fresh.txt")"
[ "$(last_json "$WORK/train_fresh.txt" steps)" = 1 ] || fail "train --fresh: $(tail -1 "$WORK/train_fresh.txt")"
# --data replaces the config's data_dir (a missing one is an error naming it); --threads < 0 is refused.
if "$BIN" train --config "$WORK/tiny.json" --out "$WORK/train_nodata" --data "$WORK/nodata" --max-steps 1 --quiet \
    > /dev/null 2> "$WORK/train_nodata.err"; then fail "train --data of a missing folder: exit 0"; fi
grep -q "$WORK/nodata" "$WORK/train_nodata.err" || fail "train --data: the error does not name it: $(cat "$WORK/train_nodata.err")"
if "$BIN" train --config "$WORK/tiny.json" --out "$WORK/train_t" --threads -1 --max-steps 1 --quiet \
    > /dev/null 2> "$WORK/train_t.err"; then fail "train --threads -1: exit 0"; fi
grep -q "threads must be in \[0, 1024\]" "$WORK/train_t.err" || fail "train --threads -1: $(cat "$WORK/train_t.err")"
rc=0; "$BIN" register "$FRAG/cloud_bin_6.ds025.ply" "$FRAG/cloud_bin_0.ds025.ply" --model "$WORK/train/model.bin" \
    --json > "$WORK/register_model.txt" || rc=$?
[ "$rc" = 0 ] || [ "$rc" = 3 ] || fail "register --model (2-step model) exited $rc"  # 3: no pose, fair for 2 steps
grep -q '"status"' "$WORK/register_model.txt" || fail "register --model: no JSON summary"
# The learned report names the coarse level's superpoints (fewer than the points), in JSON and text.
/usr/bin/python3 -c 'import json, sys; n = json.loads(open(sys.argv[1]).read().splitlines()[-1])["n_points"]
sys.exit(not (0 < n["src_superpoints"] < n["src_down"] and 0 < n["tgt_superpoints"] < n["tgt_down"]))' \
    "$WORK/register_model.txt" || fail "register --model: superpoint counts: $(tail -1 "$WORK/register_model.txt")"
grep -Eq "^downsampled [0-9]+ / [0-9]+ points \([0-9]+ / [0-9]+ superpoints\), " "$WORK/register_model.txt" \
    || fail "register --model: no superpoints in the report: $(head -5 "$WORK/register_model.txt")"
"$BIN" retune "$WORK/train/model.bin" --ot-override '{"fine_ot": {"tau": 0.05}}' --out "$WORK/retuned.bin" \
    > /dev/null || fail "retune exited $?"
cmp -s "$WORK/train/model.bin" "$WORK/retuned.bin" && fail "retune: the file is unchanged"

# demo with a one-pass model: both rows, the learned one registered as the FPFH one.
"$BIN" demo --data "$DATA" --model "$SRC/models/cotreg-cpu-small-v1t.bin" $V --threads 2 --json > "$WORK/demo.txt" \
    || fail "demo exited $?: $(tail -3 "$WORK/demo.txt")"
grep -q "== FPFH" "$WORK/demo.txt" || fail "demo: no FPFH row"
grep -q "== COTReg" "$WORK/demo.txt" || fail "demo: no COTReg row: $(cat "$WORK/demo.txt")"
[ "$(last_json "$WORK/demo.txt" cotreg ok)" = true ] || fail "demo: the JSON lacks the registered COTReg row: $(tail -1 "$WORK/demo.txt")"
# --estimator lgr is the learned row's: the FPFH row (no patch groups) runs RANSAC and says so
# (before session 35 the demo stopped at the FPFH row with "estimator lgr needs correspondences grouped ...").
"$BIN" demo --data "$DATA" --model "$SRC/models/cotreg-cpu-small-v1t.bin" $V --estimator lgr --threads 2 --json \
    > "$WORK/demo_lgr.txt" 2>&1 || fail "demo --estimator lgr exited $?: $(tail -3 "$WORK/demo_lgr.txt")"
grep -q "== FPFH + ransac (voxel 0.05 m; --estimator lgr needs the learned path" "$WORK/demo_lgr.txt" \
  || fail "demo --estimator lgr: the FPFH header does not say it runs RANSAC: $(grep '== FPFH' "$WORK/demo_lgr.txt")"
[ "$(last_json "$WORK/demo_lgr.txt" fpfh_estimator)" = '"ransac"' ] || fail "demo --estimator lgr: $(tail -1 "$WORK/demo_lgr.txt")"
[ "$(last_json "$WORK/demo_lgr.txt" cotreg ok)" = true ] || fail "demo --estimator lgr: no learned pose: $(tail -1 "$WORK/demo_lgr.txt")"
# No pose for the learned row (one RANSAC iteration) is exit 3; a --model that does not exist is an error.
rc=0; "$BIN" demo --data "$DATA" --model "$SRC/models/cotreg-cpu-small-v1t.bin" $V --max-iterations 1 --threads 2 --json \
    > "$WORK/demo_nopose.txt" 2>&1 || rc=$?
[ "$rc" = 3 ] || fail "demo without a learned pose exited $rc, not 3"
[ "$(last_json "$WORK/demo_nopose.txt" cotreg ok)" = false ] || fail "demo without a learned pose: $(tail -1 "$WORK/demo_nopose.txt")"
if "$BIN" demo --data "$DATA" --model "$WORK/no_such_model.bin" $V > /dev/null 2> "$WORK/demo_missing.err"; then
  fail "demo with a missing --model: exit 0 (fell back to FPFH?)"
fi
grep -q "no_such_model.bin: model file not found" "$WORK/demo_missing.err" || fail "demo, missing --model: $(cat "$WORK/demo_missing.err")"
echo "ok: register, ransac, convert, eval, eval --table, crops, train (and --resume), retune, demo"
