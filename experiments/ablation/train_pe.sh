#!/usr/bin/env bash
# The two matched short trainings of the Table 5 ablation's PE switch: configs/cpu-small.json's
# recipe (copied into experiments/ablation/configs/pe_{on,off}.json, which differ only in
# "positional_encoding"), same seed, STEPS optimiser steps each, one thread, one after the other.
# Resumable: a run with OUT/train_pe_<x>/checkpoint.bin continues from it (--resume).
#   experiments/ablation/train_pe.sh                  # STEPS=300
#   STEPS=1000 experiments/ablation/train_pe.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
STEPS=${STEPS:-300}
BUILD=${BUILD:-build}
DATA=${DATA:-../shared/data}
OUT=${OUT:-experiments/results/ablation/tmp}
mkdir -p "$OUT"
for pe in on off; do
  dir="$OUT/train_pe_$pe"
  resume=()
  [ -f "$dir/checkpoint.bin" ] && resume=(--resume)
  echo "== PE $pe: $STEPS steps -> $dir"
  OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE "$BUILD/cotreg" train --config "experiments/ablation/configs/pe_$pe.json" \
    --data "$DATA" --out "$dir" --max-steps "$STEPS" --threads 1 --quiet --json "${resume[@]}"
done
