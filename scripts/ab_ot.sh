#!/usr/bin/env bash
# A/B of two ot_compare builds on one saved bundle, alternating base and new in every round
# so that the machine's drift (+-10 % over minutes here) hits both alike. One thread.
#
#   scripts/ab_ot.sh BASE_BUILD NEW_BUILD BUNDLE [ROUNDS=8] [REPEATS=5]
#
# BUNDLE: a folder written by the peer (scripts/bench_ot.sh leaves them in $OUT/n$N). A base
# build of an earlier commit:
#   git worktree add /tmp/base REV && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release \
#     -DCOTREG_DATA_DIR=$PWD/../shared/data && cmake --build /tmp/base/build --target ot_compare -j2
# Prints per round the median per-outer time of REPEATS solves for each, new / base and the time
# of the last solve's H steps (the GEMMs: the machine's GEMM rate of the moment), then the median
# ratio. Extra ot_compare flags for the new build only: NEW_FLAGS="--final-h 1".
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,12p "$0" >&2; exit 2; }
base=$1/ot_compare new=$2/ot_compare bundle=$3 rounds=${4:-8} repeats=${5:-5}
for b in "$base" "$new"; do [ -x "$b" ] || { echo "ab_ot.sh: no executable $b" >&2; exit 1; }; done
[ -s "$bundle/params.json" ] || { echo "ab_ot.sh: $bundle/params.json missing (not a peer bundle)" >&2; exit 1; }
export OMP_WAIT_POLICY=PASSIVE
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for r in $(seq 1 "$rounds"); do
  "$base" "$bundle" --threads 1 --sinkhorn-repeats 1 --sinkhorn-iters 1 --float 0 --repeats "$repeats" > "$tmp/base_$r.json"
  # shellcheck disable=SC2086
  "$new" "$bundle" --threads 1 --sinkhorn-repeats 1 --sinkhorn-iters 1 --float 0 --repeats "$repeats" ${NEW_FLAGS:-} > "$tmp/new_$r.json"
done
/usr/bin/python3 - "$tmp" "$rounds" <<'PY'
import json, sys
tmp, rounds = sys.argv[1], int(sys.argv[2])
ratios = []
for r in range(1, rounds + 1):
    b = json.load(open(f"{tmp}/base_{r}.json"))["runs"][0]
    n = json.load(open(f"{tmp}/new_{r}.json"))["runs"][0]
    ratios.append(n["coupled_per_outer_s"] / b["coupled_per_outer_s"])
    h = [sum(s["h"] for s in x["steps"]) for x in (b, n)]  # the H steps of the last solve
    print(f"round {r}: base {b['coupled_per_outer_s']:.5f} s/outer, new {n['coupled_per_outer_s']:.5f} s/outer, "
          f"new/base {ratios[-1]:.3f}; H steps {h[0]:.3f} / {h[1]:.3f} s; plan vs ref "
          f"{b['plan_max_abs_diff_rel']:.1e} / {n['plan_max_abs_diff_rel']:.1e}, E {b['E_final']:.15g} / {n['E_final']:.15g}")
s = sorted(ratios)
print(f"median new/base {s[len(s) // 2]:.3f} (min {s[0]:.3f}, max {s[-1]:.3f}) over {rounds} rounds")
PY
