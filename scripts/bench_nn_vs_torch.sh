#!/usr/bin/env bash
# Runs our nn_bench (MLP + multi-head attention, forward and forward+backward) and the PyTorch
# peer (torch_blocks_bench.py --blocks linear,mha) on the same shapes, alternating per thread
# count (1, then 2) so both see the same machine load, and prints a markdown table of medians
# and ratios ours/PyTorch. Usage: scripts/bench_nn_vs_torch.sh [build-dir] [out-dir]
# Env: SHARED (the shared/ folder with peers/), REPS (our repetitions, default 5).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
OUT=${2:-$BUILD/bench_nn}
REPS=${REPS:-5}
SHARED=${SHARED:-$(cd .. && pwd)/shared}
[ -d "$SHARED/peers" ] || SHARED=/work/shared
mkdir -p "$OUT"
cmake --build "$BUILD" --target nn_bench -j 2 >/dev/null
OPENBLAS_DIR=/usr/lib/x86_64-linux-gnu/openblas-pthread
for t in 1 2; do
  echo "== threads $t: PyTorch" >&2
  LD_LIBRARY_PATH=$OPENBLAS_DIR /usr/bin/python3 "$SHARED/peers/torch_blocks_bench.py" --blocks linear,mha \
    --threads "$t" --quiet | tail -n 1 > "$OUT/torch_t$t.json"
  echo "== threads $t: ours" >&2
  # same thread/wait-policy/malloc settings as the torch children (nn_bench also calls mallopt)
  OMP_NUM_THREADS=$t OPENBLAS_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE \
    "$BUILD/nn_bench" --benchmark_filter='BM_(MLP|MHA)_' --benchmark_repetitions="$REPS" \
    --benchmark_report_aggregates_only=true --benchmark_format=json > "$OUT/ours_t$t.json"
done
uptime >&2
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
rows = []
for t in (1, 2):
    torch = json.load(open(f"{out}/torch_t{t}.json"))
    ours = {b["run_name"]: b for b in json.load(open(f"{out}/ours_t{t}.json"))["benchmarks"] if b.get("aggregate_name") == "median"}
    def our(name):
        b = ours[name]
        return b["real_time"], b["cpu_time"], b.get("peak_MB")
    for r in torch["results"]:
        if r["block"] == "linear":
            label, key = "MLP 3x256, 4096 rows", "BM_MLP_%s"
        else:
            c = r["config"]
            label = "MHA %s N=M=%d" % (c["kind"], c["N"])
            key = "BM_MHA_%%s/%d/%d" % (c["N"], 0 if c["kind"] == "self" else 1)
        fb_real, fb_cpu, peak = our((key % "FwdBwd") + "/min_time:1.000")
        f_real, _, _ = our((key % "Fwd") + "/min_time:0.500")
        rows.append((t, label, fb_real, fb_cpu, r["fwdbwd_median_ms"], fb_real / r["fwdbwd_median_ms"],
                     f_real, r["fwd_median_ms"], f_real / r["fwd_median_ms"], peak))
print("| threads | block | ours fwd+bwd ms (cpu) | torch fwd+bwd ms | ratio | ours fwd ms | torch fwd ms | ratio | our peak MB |")
print("|---|---|---|---|---|---|---|---|---|")
for t, label, a, ac, b, r, f, tf, fr, peak in rows:
    print(f"| {t} | {label} | {a:.1f} ({ac:.1f}) | {b:.1f} | {r:.2f} | {f:.1f} | {tf:.1f} | {fr:.2f} | {peak:.1f} |")
print("torch blas_loaded:", json.load(open(f"{out}/torch_t1.json"))["blas_loaded"])
PY
