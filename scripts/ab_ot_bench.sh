#!/usr/bin/env bash
# A/B of two ot_bench builds on one Google Benchmark filter, alternating base and new in every
# round so that the machine's drift hits both alike (docs/benchmarks.md, ot/, "Session 19").
#
#   scripts/ab_ot_bench.sh BASE_BUILD NEW_BUILD FILTER [ROUNDS=5] [COUNTER=per_iter_s]
#
# BASE_BUILD / NEW_BUILD: build folders holding ot_bench (a base build of an earlier commit: see
# scripts/ab_ot.sh's header, target ot_bench). Each round runs every benchmark matching FILTER
# once per build (--benchmark_min_time 0.3); the table gives, per benchmark, COUNTER for each
# round and build, and the median over rounds of new / base.
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,10p "$0" >&2; exit 2; }
base=$1/ot_bench new=$2/ot_bench filter=$3 rounds=${4:-5} counter=${5:-per_iter_s}
for b in "$base" "$new"; do [ -x "$b" ] || { echo "ab_ot_bench.sh: no executable $b" >&2; exit 1; }; done
export OMP_WAIT_POLICY=PASSIVE
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for r in $(seq 1 "$rounds"); do
  for side in base new; do
    bin=$base
    [ "$side" = new ] && bin=$new
    "$bin" --benchmark_filter="$filter" --benchmark_min_time=0.3 --benchmark_format=json > "$tmp/${side}_$r.json" 2>/dev/null
  done
done
/usr/bin/python3 - "$tmp" "$rounds" "$counter" <<'PY'
import json, sys
tmp, rounds, counter = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def load(side, r):
    return {b["name"]: b[counter] for b in json.load(open(f"{tmp}/{side}_{r}.json"))["benchmarks"]}
base = [load("base", r) for r in range(1, rounds + 1)]
new = [load("new", r) for r in range(1, rounds + 1)]
print(f"| benchmark | base {counter} per round (us) | new (us) | new / base, median of {rounds} rounds |")
print("|---|---|---|---|")
for name in base[0]:
    b = [x[name] * 1e6 for x in base]
    n = [x[name] * 1e6 for x in new]
    q = sorted(nv / bv for nv, bv in zip(n, b))
    print(f"| {name} | {', '.join('%.2f' % v for v in b)} | {', '.join('%.2f' % v for v in n)} | {q[len(q) // 2]:.3f} |")
PY
