#!/bin/bash
# Tool test: cotreg_kpconv_calibrate voxelises each cloud at --voxel before it counts neighbours.
# Stage 0 of the pyramid is the input as given, so raw KITTI scans counted the neighbours of
# points the network never sees: a stage-0 limit of 623 at 0.3 m where the voxelised scans give 72
# (stages 1-3 were right: 76 75 66). The 2.5 cm 3DMatch fragments are already on the grid: 39.
# Usage: calibrate_tool_test.sh CALIBRATE_BIN DATA_DIR
set -euo pipefail
BIN=$1 DATA=$2
fail() { echo "FAIL: $*" >&2; exit 1; }
K=$DATA/kitti_seq00_scancontext
out=$("$BIN" --voxel 0.3 --conv-radius 4.25 "$K/000094.ply" "$K/000095.ply" "$K/000198.ply" "$K/000199.ply" 2> /dev/null)
echo "$out" | grep -q '"limits": \[72, 76, 75, 66\]' || fail "KITTI at 0.3 m: $out"
F=$DATA/3dmatch/fragments/7-scenes-redkitchen
out=$("$BIN" "$F/cloud_bin_0.ds025.ply" "$F/cloud_bin_6.ds025.ply" "$F/cloud_bin_21.ds025.ply" "$F/cloud_bin_34.ds025.ply" 2> /dev/null)
echo "$out" | grep -q '"limits": \[39, 37, 36, 36\]' || fail "3DMatch at 2.5 cm: $out"
