#!/usr/bin/env bash
# KPConv benchmarks in one go (docs/benchmarks.md, kpconv section):
#  1. our fused op (autograd kpconv + backward) at N = 4096/16384, H = 16/38, C = 64/128, 1 and 2
#     threads (build/kpconv_bench, Google Benchmark);
#  2. the peer ../shared/peers/torch_blocks_bench.py --blocks kpconv (H = 16, C = 64, 2 and 1 threads);
#  3. the same PyTorch op at the other shapes (kpconv/bench/torch_kpconv_shapes.py);
#  4. the whole backbone forward+backward on the real 3DMatch pair, paper and half-width 5 cm
#     configs, 1 and 2 threads, wall time and peak RSS (build/kpconv_backbone_bench).
# Then a table with torch/ours ratios. Every process gets the settings the peer gives its torch
# children: OMP_WAIT_POLICY=PASSIVE, MALLOC_MMAP_THRESHOLD_=32 MiB, MALLOC_TRIM_THRESHOLD_=512 MiB.
# Usage: scripts/bench_kpconv.sh [BUILD_DIR]   (results in BUILD_DIR/bench_kpconv/)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
OUT=$BUILD/bench_kpconv
# The shared/ folder: $COTREG_SHARED, else what CMake was configured with (COTREG_SHARED_DIR).
SHARED=${COTREG_SHARED:-$(sed -n 's/^COTREG_SHARED_DIR:PATH=//p' "$BUILD/CMakeCache.txt")}
PY=/usr/bin/python3
mkdir -p "$OUT"
cmake --build "$BUILD" -j2 --target kpconv_bench kpconv_backbone_bench >/dev/null
export OMP_WAIT_POLICY=PASSIVE MALLOC_MMAP_THRESHOLD_=33554432 MALLOC_TRIM_THRESHOLD_=536870912

echo "== ours: op benchmarks" >&2
"$BUILD"/kpconv_bench --benchmark_format=json --benchmark_out="$OUT/ours_op.json" \
  --benchmark_out_format=json >/dev/null

echo "== torch: peer script (H = 16, C = 64)" >&2
$PY "$SHARED/peers/torch_blocks_bench.py" --blocks kpconv --threads 2,1 --quiet | tail -1 > "$OUT/torch_peer.json"

echo "== torch: other shapes" >&2
for t in 1 2; do
  OMP_NUM_THREADS=$t OPENBLAS_NUM_THREADS=$t MKL_NUM_THREADS=$t \
    $PY kpconv/bench/torch_kpconv_shapes.py --peers "$SHARED/peers" --threads $t --sizes 4096,16384 \
    --neighbours 38 --channels 64,128 | tail -1 > "$OUT/torch_h38_t$t.json"
  OMP_NUM_THREADS=$t OPENBLAS_NUM_THREADS=$t MKL_NUM_THREADS=$t \
    $PY kpconv/bench/torch_kpconv_shapes.py --peers "$SHARED/peers" --threads $t --sizes 4096,16384 \
    --neighbours 16 --channels 128 | tail -1 > "$OUT/torch_h16c128_t$t.json"
done

echo "== ours: backbone on the real 3DMatch pair" >&2
: > "$OUT/backbone.jsonl"
for cfg in half paper; do
  for t in 1 2; do
    "$BUILD"/kpconv_backbone_bench --config $cfg --threads $t --repeats 3 >> "$OUT/backbone.jsonl"
  done
done

$PY - "$OUT" <<'PYEOF'
import glob, json, os, sys
out = sys.argv[1]
ours = {}
for b in json.load(open(os.path.join(out, "ours_op.json")))["benchmarks"]:
    name = b["name"].split("/")
    kind = "fwdbwd" if name[0].endswith("FwdBwd") else "fwd"
    n, h, c, t = map(int, name[1:5])
    ours[(kind, n, h, c, t)] = b["real_time"]
torch = {}
rows = json.load(open(os.path.join(out, "torch_peer.json")))["results"]
for f in glob.glob(os.path.join(out, "torch_h*.json")):
    rows += json.load(open(f))["results"]
for r in rows:
    cfg = r["config"]
    key = (cfg["N"], cfg["neighbours"], cfg["Cin"], r["threads"])
    torch[key] = (r["fwd_median_ms"], r["fwdbwd_median_ms"])
print("| N | H | C | threads | ours fwd+bwd ms | torch fwd+bwd ms | ratio | ours fwd ms | torch fwd ms |")
print("|---|---|---|---|---|---|---|---|---|")
for (n, h, c, t) in sorted(torch):
    fb, f = ours.get(("fwdbwd", n, h, c, t)), ours.get(("fwd", n, h, c, t))
    tf, tfb = torch[(n, h, c, t)]
    if fb is None:
        continue
    print(f"| {n} | {h} | {c} | {t} | {fb:.1f} | {tfb:.1f} | {tfb / fb:.1f}x | {f:.1f} | {tf:.1f} |")
print()
print("| backbone config | threads | points per stage | fwd ms | bwd ms | fwd+bwd ms | peak RSS MB |")
print("|---|---|---|---|---|---|---|")
for line in open(os.path.join(out, "backbone.jsonl")):
    r = json.loads(line)
    print(f"| {r['config']} | {r['threads']} | {r['points_per_stage']} | {r['fwd_ms']:.0f} | {r['bwd_ms']:.0f} | "
          f"{r['fwdbwd_ms']:.0f} | {r['peak_rss_mb']:.0f} |")
PYEOF
