#!/usr/bin/env bash
# ot/ vs its peers on identical inputs, in one go (docs/benchmarks.md, ot section).
# For each size N (= M, d = 256): the peer script ../shared/peers/pot_coupled_ot.py runs the
# numpy reference of Algorithm 1 (paper defaults) and POT (sinkhorn_unbalanced with a fixed
# iteration count, entropic GW, FGW) and saves its inputs; build/ot_compare then times our
# solver on that bundle (1 and 2 threads) and checks its plan against the reference's.
#   scripts/bench_ot.sh [sizes...]          (default: 128 256 512 1024 2048)
# Env: BUILD (default build), PEERS (default ../shared/peers or /work/shared/peers),
#      OUT (default /tmp/cotreg_bench_ot), SK_ITERS (1000), GW_ITERS (20),
#      REUSE_PEER=1 (keep an existing peer run and bundle in OUT; re-time ours only),
#      STUDY=1 (also what inner_tol / eps-scaling change, ot_compare --study), REPEATS (3),
#      TABLE_ONLY=1 (print the tables from the JSON files already in OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
PEERS=${PEERS:-../shared/peers}
[ -f "$PEERS/pot_coupled_ot.py" ] || PEERS=/work/shared/peers
OUT=${OUT:-/tmp/cotreg_bench_ot}
SK_ITERS=${SK_ITERS:-1000}
GW_ITERS=${GW_ITERS:-20}
SIZES=${*:-128 256 512 1024 2048}
cmake --build "$BUILD" --target ot_compare -j2 >/dev/null 2>&1 || { echo "build of ot_compare failed" >&2; exit 1; }
# Idle OpenMP threads sleep instead of spinning: on a shared 2-core machine spinning workers
# starve the other thread (the peers README sets the same for torch).
export OMP_WAIT_POLICY=PASSIVE
mkdir -p "$OUT"
for n in $SIZES; do
  [ "${TABLE_ONLY:-0}" = 1 ] && break
  echo "== N = M = $n, d = 256" >&2
  if [ "${REUSE_PEER:-0}" != 1 ] || [ ! -s "$OUT/peer_$n.json" ]; then
    /usr/bin/python3 "$PEERS/pot_coupled_ot.py" --n "$n" --m "$n" --d 256 --seed 0 --quiet \
      --eps-list 0.01 --pot-methods sinkhorn --pot-iters "$SK_ITERS" --pot-stopthr 0 \
      --gw-eps-list 0.01 --gw-iters "$GW_ITERS" --save "$OUT/n$n/" | tail -n 1 > "$OUT/peer_$n.json"
  fi
  "$BUILD/ot_compare" "$OUT/n$n" --threads 1,2 --sinkhorn-eps 0.01 \
    --sinkhorn-iters "$SK_ITERS" --study "${STUDY:-0}" --repeats "${REPEATS:-3}" > "$OUT/ours_$n.json"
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
        max(r1["plan_max_abs_diff_rel"], r2["plan_max_abs_diff_rel"]),
        ", ".join(b.split("/")[-1] for b in peer.get("blas_loaded") or [])))
study = [(n, json.load(open("%s/ours_%s.json" % (out, n))).get("study")) for n in sizes]
if any(s for _, s in study):
    print()
    print("| N | variant | time | inner half-steps | E(xi2=1) | mass | row L1 | col L1 | max fp residual "
          "| plan L1 vs paper (rel) | row argmax agreement |")
    print("|---" * 11 + "|")
    for n, st in study:
        for r in st or []:
            print("| %s | %s | %.2f s | %d | %.6g | %.6g | %.4g | %.4g | %.2g | %.3g | %.3f |" % (
                n, r["variant"], r["seconds"], r["inner_steps_total"], r["E_xi2_end"], r["mass"],
                r["row_l1"], r["col_l1"], r["max_fixed_point_residual"], r["plan_l1_vs_paper_rel"],
                r["row_argmax_agree_vs_paper"]))
PY
