#!/bin/bash
# The evaluation every training run in docs/models/README.md gets, as one command:
#   1. store the inference OT setting chosen for v1t (tau 0.05, both levels) in RUN/model_t.bin
#      (`cotreg retune`; the weights are unchanged);
#   2. the paper's Table 1/2 layout on the validation pairs, COT and mutual NN rows, no FPFH row
#      (RUN/eval_table/);
#   3. registration recall over RANSAC seeds 0..N-1, learned and FPFH rows (RUN/rr_seeds/,
#      scripts/rr_seeds.sh).
# Usage: scripts/eval_run.sh RUN_DIR [DATA] [N]
#   defaults: DATA ../shared/data/3dmatch, N 5
# env: THREADS (1), COTREG_BIN (build/cotreg), MODEL_EXTRA (passed to rr_seeds.sh, e.g.
# "--rotation-search plane" or "--matcher mnn"; then only step 3 runs, into RUN/rr_seeds_<flags>/,
# e.g. RUN/rr_seeds_matcher_mnn/).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
RUN=${1:?usage: scripts/eval_run.sh RUN_DIR [DATA] [N]}
DATA=${2:-$ROOT/../shared/data/3dmatch}
N=${3:-5}
BIN=${COTREG_BIN:-$ROOT/build/cotreg}
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=${THREADS:-1}
[ -f "$RUN/model.bin" ] || { echo "eval_run.sh: $RUN/model.bin: no such file (is $RUN a finished training run?)" >&2; exit 1; }
"$BIN" retune "$RUN/model.bin" --ot-override '{"coarse_ot": {"tau": 0.05}, "fine_ot": {"tau": 0.05}}' \
    --out "$RUN/model_t.bin"
if [ -z "${MODEL_EXTRA:-}" ]; then
  "$BIN" eval "$DATA" --table --model "$RUN/model_t.bin" --matchers cot,mnn --no-fpfh \
      --threads "$OMP_NUM_THREADS" --out "$RUN/eval_table" > /dev/null
  cat "$RUN/eval_table/table.md"
  COTREG_BIN=$BIN THREADS=$OMP_NUM_THREADS "$ROOT/scripts/rr_seeds.sh" "$RUN/model_t.bin" "$DATA" "$N" "$RUN/rr_seeds"
else
  COTREG_BIN=$BIN THREADS=$OMP_NUM_THREADS MODEL_EXTRA=$MODEL_EXTRA "$ROOT/scripts/rr_seeds.sh" \
      "$RUN/model_t.bin" "$DATA" "$N" "$RUN/rr_seeds_$(echo "$MODEL_EXTRA" | sed 's/^-*//; s/[^A-Za-z0-9]\+/_/g')"
fi
