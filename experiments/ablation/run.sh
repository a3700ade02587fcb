#!/usr/bin/env bash
# The whole Table 5 ablation in one command: the shipped model's OS / SM rows, plus the PE rows
# from the matched retrained pair, which build/experiment_ablation picks up by itself from
# experiments/results/ablation/tmp/train_pe_{on,off}/ once experiments/ablation/train_pe.sh has run
# (TRAIN=1 runs it here first: STEPS optimiser steps per model on one thread).
#   experiments/ablation/run.sh [extra experiment_ablation flags, e.g. --model FILE]
#   TRAIN=1 STEPS=300 experiments/ablation/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${BUILD:-build}
DATA=${DATA:-../shared/data}
STEPS=${STEPS:-300}
if [ "${TRAIN:-0}" = 1 ]; then STEPS=$STEPS BUILD=$BUILD DATA=$DATA experiments/ablation/train_pe.sh; fi
OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} "$BUILD/experiment_ablation" --data "$DATA" --threads 1 "$@"
