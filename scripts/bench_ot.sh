#!/usr/bin/env bash
# ot/ vs its peers on identical inputs, in one go (docs/benchmarks.md, ot section).
# For each size N (= M, d = 256): the peer script ../shared/peers/pot_coupled_ot.py runs the
# numpy reference of Algorithm 1 (paper defaults) and POT (sinkhorn_unbalanced with a fixed
# iteration count, entropic GW, FGW) and saves its inputs; build/ot_compare then times our
# solver on that bundle (1 and 2 threads) and checks its plan against the reference's.
#   scripts/bench_ot.sh [sizes...]          (default: 128 256 512 1024 2048)
# Env: BUILD (default build), PEERS (default ../shared/peers or /work/shared/peers),
#      OUT (default /tmp/cotreg_bench_ot), SK_ITERS (1000), GW_ITERS (20).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
PEERS=${PEERS:-../shared/peers}
[ -f "$PEERS/pot_coupled_ot.py" ] || PEERS=/work/shared/peers
OUT=${OUT:-/tmp/cotreg_bench_ot}
SK_ITERS=${SK_ITERS:-1000}
GW_ITERS=${GW_ITERS:-20}
SIZES=${*:-128 256 512 1024 2048}
cmake --build "$BUILD" --target ot_compare -j2 >/dev/null
# Idle OpenMP threads sleep instead of spinning: on a shared 2-core machine spinning workers
# starve the other thread (the peers README sets the same for torch).
export OMP_WAIT_POLICY=PASSIVE
mkdir -p "$OUT"
for n in $SIZES; do
  echo "== N = M = $n, d = 256" >&2
  /usr/bin/python3 "$PEERS/pot_coupled_ot.py" --n "$n" --m "$n" --d 256 --seed 0 --quiet \
    --eps-list 0.01 --pot-methods sinkhorn --pot-iters "$SK_ITERS" --pot-stopthr 0 \
    --gw-eps-list 0.01 --gw-iters "$GW_ITERS" --save "$OUT/n$n/" | tail -n 1 > "$OUT/peer_$n.json"
  "$BUILD/ot_compare" "$OUT/n$n" --threads 1,2 --repeats 3 --sinkhorn-eps 0.01 \
    --sinkhorn-iters "$SK_ITERS" > "$OUT/ours_$n.json"
done
/usr/bin/python3 - "$OUT" $SIZES <<'PY'
import json, sys
out, sizes = sys.argv[1], sys.argv[2:]
print("| N | numpy ref / outer | ours 1 thr / outer | ours 2 thr / outer | ref / ours (1 thr, 2 thr) "
      "| POT sinkhorn_unbalanced %s it | ours same | POT / ours | POT entropic GW / outer | POT FGW / outer "
      "| plan vs ref (max rel) | BLAS (peer) |" % json.load(open("%s/ours_%s.json" % (out, sizes[0])))["runs"][0]["sinkhorn_iters"])
print("|---" * 12 + "|")
for n in sizes:
    peer = json.load(open("%s/peer_%s.json" % (out, n)))
    ours = json.load(open("%s/ours_%s.json" % (out, n)))
    ref = peer["reference"]["time_per_outer_s"]
    r1, r2 = ours["runs"][0], ours["runs"][-1]
    pot = [r for r in peer["unbalanced"] if r["solver"] == "pot.sinkhorn_unbalanced"][0]
    gw = [r for r in peer["gromov"] if r["solver"] == "pot.entropic_gromov_wasserstein"][0]
    fgw = [r for r in peer["gromov"] if r["solver"] == "pot.fused_gromov_wasserstein"][0]
    sk = min(r1["sinkhorn_s"], r2["sinkhorn_s"])
    print("| %s | %.4f s | %.4f s | %.4f s | %.1fx, %.1fx | %.3f s | %.3f s | %.1fx | %.4f s | %.4f s | %.1e | %s |" % (
        n, ref, r1["coupled_per_outer_s"], r2["coupled_per_outer_s"], ref / r1["coupled_per_outer_s"],
        ref / r2["coupled_per_outer_s"], pot["time_s"], sk, pot["time_s"] / sk,
        gw.get("time_per_outer_s") or float("nan"), fgw.get("time_per_outer_s") or float("nan"),
        max(r1["plan_max_abs_diff_rel"], r2["plan_max_abs_diff_rel"]), peer.get("blas_loaded")))
PY
