#!/bin/bash
# The OT layer's settings at inference, on one trained model: the paper's coupled OT (eps 1e-3,
# 100 inner steps, far from converged) against larger eps, more inner steps and converged inner
# loops, for COT, COT without SM (cot-pm) and mutual NN, at equal #samples. The weights are
# unchanged: `cotreg eval --ot-override` changes only the solvers (docs/cli.md).
#
# Usage: scripts/ot_inference_sweep.sh [MODEL] [DATA] [OUT] [THREADS]
#   defaults: models/cotreg-cpu-small-v1.bin ../shared/data/3dmatch otsweep 1
# Writes OUT/<setting>/table.{md,json} and prints one summary line per setting, group and matcher
# (IR % and registered pairs at each #samples). About 3 minutes for the 5 dev pairs on 1 thread,
# most of it the converged setting.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODEL=${1:-$ROOT/models/cotreg-cpu-small-v1.bin}
DATA=${2:-$ROOT/../shared/data/3dmatch}
OUT=${3:-otsweep}
THREADS=${4:-1}
BIN=${COTREG_BIN:-$ROOT/build/cotreg}
mkdir -p "$OUT"
SETTINGS=(
  "paper|"
  "coarse-eps0.01|{\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.01|{\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.05|{\"coarse_ot\": {\"eps\": 0.05, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.05, \"n_inner\": 1000}}"
  "converged|{\"coarse_ot\": {\"n_inner\": 20000, \"inner_tol\": 1e-6}, \"fine_ot\": {\"n_inner\": 20000, \"inner_tol\": 1e-6}}"
)
for s in "${SETTINGS[@]}"; do
  name=${s%%|*}
  ov=${s#*|}
  args=()
  [ -n "$ov" ] && args=(--ot-override "$ov")
  OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=$THREADS "$BIN" eval "$DATA" --table --model "$MODEL" \
    --samples-list 5000 1000 250 100 50 --matchers cot mnn cot-pm --estimators ransac --no-fpfh --fresh \
    --out "$OUT/$name" "${args[@]}" > "$OUT/$name.log" 2>&1
done
python3 - "$OUT" "${SETTINGS[@]%%|*}" <<'PY'
import json, sys
out = sys.argv[1]
print("setting | group | matcher | #samples | IR (%) | registered (official) | model s/pair")
for name in sys.argv[2:]:
    j = json.load(open("%s/%s/table.json" % (out, name)))
    for g in j["groups"]:
        for m in g["methods"]:
            bs = m["by_samples"]
            print("%s | %s | %s | %s | %s | %s | %.2f" % (
                name, g["group"], m["method"],
                "/".join(str(b["samples"]) for b in bs),
                "/".join("%.1f" % (100 * b["inlier_ratio"]) for b in bs),
                "/".join("%d" % b["estimators"]["ransac"]["succeeded"] for b in bs),
                m["model_s"]))
PY
