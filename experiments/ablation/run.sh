#!/usr/bin/env bash
# The whole Table 5 ablation in one command: the shipped model's OS / SM rows, plus the PE rows
# from the matched retrained pair when experiments/ablation/train_pe.sh has produced it (run that
# first, or TRAIN=1 to run it here; it takes STEPS optimiser steps per model on one thread).
#   experiments/ablation/run.sh [extra ablation flags]
#   TRAIN=1 STEPS=300 experiments/ablation/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${BUILD:-build}
DATA=${DATA:-../shared/data}
STEPS=${STEPS:-300}
TMP=experiments/results/ablation/tmp
[ "${TRAIN:-0}" = 1 ] && STEPS=$STEPS BUILD=$BUILD DATA=$DATA experiments/ablation/train_pe.sh
args=(--data "$DATA")
on=$TMP/train_pe_on/model.bin off=$TMP/train_pe_off/model.bin
if [ -f "$on" ] && [ -f "$off" ]; then
  steps_on=$(($(wc -l < "$TMP/train_pe_on/train_log.csv") - 1))
  steps_off=$(($(wc -l < "$TMP/train_pe_off/train_log.csv") - 1))
  args+=(--model-pe-on "$on" --model-pe-off "$off"
         --retrain-note "PE on: $steps_on steps, PE off: $steps_off steps, configs/cpu-small.json recipe, seed 0, 1 thread; experiments/ablation/train_pe.sh")
fi
OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} "$BUILD/experiment_ablation" "${args[@]}" "$@"
