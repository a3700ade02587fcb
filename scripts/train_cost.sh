#!/usr/bin/env bash
# CPU seconds per training step and peak RSS of each training config, measured on generated crop
# pairs only (the expensive items; posed rgbd_tabletop_box pairs are ~20x cheaper), 1 thread.
# Usage: scripts/train_cost.sh [BUILD_DIR] [DATA_DIR] [STEPS]
# env: CONFIGS (names under configs/, default "cpu-small 3dmatch").
# Prints one line per config: user CPU s/step, wall s/step, peak RSS. On a loaded machine wall time
# is inflated; user CPU time is the figure to compare.
set -euo pipefail
build="${1:-build}"
data="$(realpath "${2:-../shared/data}")"
steps="${3:-6}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for name in ${CONFIGS:-cpu-small 3dmatch}; do
  /usr/bin/python3 - "$name" "$tmp" "$data" <<'PY'
import json, sys
name, tmp, data = sys.argv[1:4]
c = json.load(open(f"configs/{name}.json"))
c.pop("validation", None)
c["datasets"] = []
c["scales"] = {k: v for k, v in c.get("scales", {}).items() if k in c.get("scans", [])}  # posed sources dropped
if not c["scales"]:
    c.pop("scales")
c["data_dir"] = data
json.dump(c, open(f"{tmp}/{name}.json", "w"), indent=1)
PY
  OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE /usr/bin/time -v "$build/cotreg" train --config "$tmp/$name.json" \
      --out "$tmp/out_$name" --threads 1 --max-steps "$steps" --quiet > "$tmp/$name.log" 2>&1
  user=$(grep "User time" "$tmp/$name.log" | awk '{print $NF}')
  rss=$(grep "Maximum resident" "$tmp/$name.log" | awk '{print $NF}')
  wall=$(awk -F, 'NR>1 {s+=$10} END {print s}' "$tmp/out_$name/train_log.csv")
  awk -v n="$name" -v u="$user" -v w="$wall" -v r="$rss" -v k="$steps" \
      'BEGIN {printf "%-10s %6.2f CPU s/step  %7.2f wall s/step  peak RSS %5.0f MB\n", n, u / k, w / k, r / 1024}'
done
