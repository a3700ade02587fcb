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
#      FLOAT (1): also time the same solve in float32 (ot_compare --float) and print its table,
#      TABLE_ONLY=1 (print the tables from the JSON files already in OUT),
#      MEDIAN_RUNS="OUT1 OUT2 ..." (only print, per size, every run's ratios and their median,
#      from OUT directories of earlier runs),
#      REF_THREADS (unset): pin the peer run (numpy reference, POT, GW) to this many BLAS threads
#      (OPENBLAS_NUM_THREADS, OMP_NUM_THREADS); unset leaves OpenBLAS at its default, all cores,
#      WAIT_POLICY (PASSIVE): OMP_WAIT_POLICY for our side; "default" unsets it (libgomp spins
#      a while before sleeping: on an idle machine the parallel regions then cost far less),
#      POT_REPEATS (5): POT's sinkhorn_unbalanced is timed again on the bundle's Cpq, mu, nu,
#      POT_REPEATS calls each with OpenBLAS on 1 and on 2 threads (median), against our
#      sinkhorn_log with the same iterations, POT_REPEATS calls per thread count (median).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
PEERS=${PEERS:-../shared/peers}
[ -f "$PEERS/pot_coupled_ot.py" ] || PEERS=/work/shared/peers
OUT=${OUT:-/tmp/cotreg_bench_ot}
SK_ITERS=${SK_ITERS:-1000}
GW_ITERS=${GW_ITERS:-20}
SIZES=${*:-128 256 512 1024 2048}
if [ -n "${MEDIAN_RUNS:-}" ]; then
  /usr/bin/python3 - "$SIZES" $MEDIAN_RUNS <<'PY'
import json, statistics as st, sys
sizes, runs = sys.argv[1].split(), sys.argv[2:]
load = lambda d, f: json.load(open("%s/%s" % (d, f)))
cs = lambda v, fmt: ", ".join(fmt % x for x in v)
print("| N | numpy ref / outer (runs %s) | ours 1 thr / outer | ref / ours, 1 thr | median | ours 2 thr / outer "
      "| ref / ours, 2 thr | median | plan vs ref (max rel) |" % ", ".join(str(i + 1) for i in range(len(runs))))
print("|---" * 9 + "|")
for n in sizes:
    ref = [load(d, "peer_%s.json" % n)["reference"]["time_per_outer_s"] for d in runs]
    ours = [load(d, "ours_%s.json" % n)["runs"] for d in runs]
    o1, o2 = [r[0]["coupled_per_outer_s"] for r in ours], [r[-1]["coupled_per_outer_s"] for r in ours]
    same = all(r[0]["E_final"] == r[-1]["E_final"] for r in ours)
    r1, r2 = [a / b for a, b in zip(ref, o1)], [a / b for a, b in zip(ref, o2)]
    plan = max(max(x["plan_max_abs_diff_rel"] for x in r) for r in ours)
    print("| %s | %s | %s | %s | %.1fx | %s | %s | %.1fx | %.1e%s |" % (n, cs(ref, "%.4f"), cs(o1, "%.4f"), cs(r1, "%.1f"),
          st.median(r1), cs(o2, "%.4f"), cs(r2, "%.1f"), st.median(r2), plan, "" if same else " (1 != 2 threads!)"))
print()
print("| N | POT 1 thr (median of its calls, per run) | ours 1 thr | POT / ours | median | POT 2 thr | ours 2 thr "
      "| POT / ours | median |")
print("|---" * 9 + "|")
for n in sizes:
    cells = []
    for t, idx in ((1, 0), (2, -1)):
        p = [load(d, "pot_%s_t%d.json" % (n, t))["median_s"] for d in runs]
        o = [load(d, "ours_%s.json" % n)["runs"][idx]["sinkhorn_s"] for d in runs]
        r = [a / b for a, b in zip(p, o)]
        cells.append("%s | %s | %s | %.1fx" % (cs(p, "%.3f"), cs(o, "%.3f"), cs(r, "%.1f"), st.median(r)))
    print("| %s | %s |" % (n, " | ".join(cells)))
PY
  exit 0
fi
cmake --build "$BUILD" --target ot_compare -j2 >/dev/null 2>&1 || { echo "build of ot_compare failed" >&2; exit 1; }
# Idle OpenMP threads sleep instead of spinning: on a shared 2-core machine spinning workers
# starve the other thread (the peers README sets the same for torch). WAIT_POLICY=default leaves
# libgomp's own policy (spin a while, then sleep) for a machine nothing else runs on.
if [ "${WAIT_POLICY:-PASSIVE}" = default ]; then unset OMP_WAIT_POLICY; else export OMP_WAIT_POLICY=${WAIT_POLICY:-PASSIVE}; fi
mkdir -p "$OUT"
for n in $SIZES; do
  [ "${TABLE_ONLY:-0}" = 1 ] && break
  echo "== N = M = $n, d = 256" >&2
  if [ "${REUSE_PEER:-0}" != 1 ] || [ ! -s "$OUT/peer_$n.json" ]; then
    ${REF_THREADS:+env OPENBLAS_NUM_THREADS=$REF_THREADS OMP_NUM_THREADS=$REF_THREADS} \
    /usr/bin/python3 "$PEERS/pot_coupled_ot.py" --n "$n" --m "$n" --d 256 --seed 0 --quiet \
      --eps-list 0.01 --pot-methods sinkhorn --pot-iters "$SK_ITERS" --pot-stopthr 0 \
      --gw-eps-list 0.01 --gw-iters "$GW_ITERS" --save "$OUT/n$n/" | tail -n 1 > "$OUT/peer_$n.json"
  fi
  "$BUILD/ot_compare" "$OUT/n$n" --threads 1,2 --sinkhorn-eps 0.01 --sinkhorn-repeats "${POT_REPEATS:-5}" \
    --sinkhorn-iters "$SK_ITERS" --study "${STUDY:-0}" --float "${FLOAT:-1}" --repeats "${REPEATS:-3}" > "$OUT/ours_$n.json"
  # POT on equal work, thread for thread: the same call as the peer's (eps 0.01, tau, stopThr 0,
  # SK_ITERS iterations, the peer's malloc tuning), repeated; OpenBLAS threads fixed per process.
  for thr in 1 2; do
    OPENBLAS_NUM_THREADS=$thr OMP_NUM_THREADS=$thr /usr/bin/python3 - "$OUT/n$n" "$SK_ITERS" "${POT_REPEATS:-5}" \
        "$PEERS" "$thr" > "$OUT/pot_${n}_t$thr.json" <<'PY'
import json, sys, time
bundle, iters, reps, peers, thr = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
sys.path.insert(0, peers)
from pot_coupled_ot import tune_malloc
tuned = tune_malloc()
import numpy as np, ot
tau = json.load(open(bundle + "/params.json"))["tau"]
C, mu, nu = (np.load("%s/%s.npy" % (bundle, k)) for k in ("Cpq", "mu", "nu"))
times = []
for _ in range(reps):
    t0 = time.perf_counter()
    G = ot.unbalanced.sinkhorn_unbalanced(mu, nu, C, 0.01, tau, method="sinkhorn", numItermax=iters, stopThr=0)
    times.append(time.perf_counter() - t0)
print(json.dumps({"threads": thr, "iters": iters, "times_s": times, "median_s": sorted(times)[len(times) // 2],
                  "malloc_tuned": tuned, "mass": float(G.sum()), "finite": bool(np.isfinite(G).all())}))
PY
  done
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
print()
print("| N | POT sinkhorn_unbalanced %s it, 1 thr | ours, 1 thr | POT / ours | POT, 2 thr | ours, 2 thr | POT / ours |"
      % json.load(open("%s/ours_%s.json" % (out, sizes[0])))["runs"][0]["sinkhorn_iters"])
print("|---" * 7 + "|")
for n in sizes:
    try:
        pot = [json.load(open("%s/pot_%s_t%d.json" % (out, n, t))) for t in (1, 2)]
    except FileNotFoundError:
        continue
    runs = json.load(open("%s/ours_%s.json" % (out, n)))["runs"]
    cells = []
    for p, r in zip(pot, (runs[0], runs[-1])):
        cells += ["%.4f s (%d)" % (p["median_s"], len(p["times_s"])),
                  "%.4f s (%d)" % (r["sinkhorn_s"], r.get("sinkhorn_repeats", 0)), "%.1fx" % (p["median_s"] / r["sinkhorn_s"])]
    print("| %s | %s |" % (n, " | ".join(cells)))
print()
print("| N | numpy ref / outer | ours float32, 1 thr / outer | 2 thr / outer | ref / ours float32 (1 thr, 2 thr) "
      "| float32 plan vs ref (max rel) | float32 plan vs our double (L1 rel) | row argmax = double | E float32 / E double |")
print("|---" * 9 + "|")
for n in sizes:
    ours = json.load(open("%s/ours_%s.json" % (out, n)))
    if not ours.get("float_runs"):
        continue
    ref = json.load(open("%s/peer_%s.json" % (out, n)))["reference"]["time_per_outer_s"]
    f1, f2 = ours["float_runs"][0], ours["float_runs"][-1]
    print("| %s | %.4f s | %.4f s | %.4f s | %.1fx, %.1fx | %.1e | %.1e | %.3f | %.6f |" % (
        n, ref, f1["coupled_per_outer_s"], f2["coupled_per_outer_s"], ref / f1["coupled_per_outer_s"],
        ref / f2["coupled_per_outer_s"], max(f1["plan_max_abs_diff_rel"], f2["plan_max_abs_diff_rel"]),
        f1["plan_l1_vs_double_rel"], f1["row_argmax_agree_vs_double"], f1["E_final"] / f1["E_final_double"]))
print()
print("| N | where 1 thread spends a solve (last repeat, sums over the outer steps) | steps 0, 1, 2 | a late step | workspace |")
print("|---" * 5 + "|")
for n in sizes:
    r = json.load(open("%s/ours_%s.json" % (out, n)))["runs"][0]
    st = r.get("steps") or []
    if not st:
        continue
    tot = lambda k: sum(s[k] for s in st)
    print("| %s | %.3f s: H %.3f, inner %.3f, plan %.3f, objective %.3f, kernel %.3f | %s s | %.4f s | %.0f MB |" % (
        n, tot("s"), tot("h"), tot("inner"), tot("plan"), tot("diag"), tot("kernel"),
        ", ".join("%.4f" % s["s"] for s in st[:3]), st[-1]["s"], r["workspace_MB"]))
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
