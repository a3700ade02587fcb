#!/bin/bash
# Registration recall over RANSAC seeds: `cotreg eval DATA --seed S --json` for the learned model
# (register defaults: all correspondences) and for FPFH + RANSAC, seeds 0..N-1, printing each
# pair's official success and RANSAC inliers per seed, and the mean recall. One seed is one draw:
# a pair near the edge registers for some seeds and not others.
# Usage: scripts/rr_seeds.sh [MODEL] [DATA] [N] [OUT]
#   defaults: models/cotreg-cpu-small-v1t.bin ../shared/data/3dmatch 5 rr_seeds
# env: EXTRA (more eval flags for both rows, e.g. "--confidence 1"), MODEL_EXTRA (flags for the
# learned row only, e.g. "--rotation-search o24": the FPFH row refuses learned-path flags),
# THREADS (1), COTREG_BIN.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODEL=${1:-$ROOT/models/cotreg-cpu-small-v1t.bin}
DATA=${2:-$ROOT/../shared/data/3dmatch}
N=${3:-5}
OUT=${4:-rr_seeds}
BIN=${COTREG_BIN:-$ROOT/build/cotreg}
mkdir -p "$OUT"
for s in $(seq 0 $((N - 1))); do
  # shellcheck disable=SC2086
  OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=${THREADS:-1} "$BIN" eval "$DATA" --model "$MODEL" --seed "$s" ${EXTRA:-} ${MODEL_EXTRA:-} --json --out "$OUT/model_$s" > /dev/null 2>&1 || true
  # shellcheck disable=SC2086
  OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=${THREADS:-1} "$BIN" eval "$DATA" --seed "$s" ${EXTRA:-} --json --out "$OUT/fpfh_$s" > /dev/null 2>&1 || true
done
python3 - "$OUT" "$N" "$(basename "$MODEL")" <<'PY'
import json, sys
out, n, name = sys.argv[1], int(sys.argv[2]), sys.argv[3]
for row, label in (("model", name), ("fpfh", "FPFH + RANSAC")):
    total = []
    for s in range(n):
        j = json.load(open("%s/%s_%d/results.json" % (out, row, s)))
        cells = []
        for r in j["pairs"]:
            ok = r.get("metrics", {}).get("success_rr", False)
            inl = r.get("ransac", {}).get("inliers", 0)
            cells.append("%s-%s:%s(%d)" % (r.get("target_id"), r.get("source_id"), "Y" if ok else "n", inl))
        sm = j["summary"]
        total.append(sm.get("rr_succeeded", 0))
        print("%s seed %d: official %d/%d  %s" % (label, s, sm.get("rr_succeeded", 0), sm.get("rr_counted", 0), " ".join(cells)))
    print("%s: mean official successes over %d seeds %.1f (%s)" % (label, n, sum(total) / n, ", ".join(map(str, total))))
PY
