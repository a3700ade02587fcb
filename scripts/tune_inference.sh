#!/bin/bash
# Chooses the OT layer's inference settings of a trained model on a held-out crop set, never on
# the validation pairs (protocol: docs/decisions.md, "Tuning the OT layer at inference").
#
#   1. writes the tuning set: `cotreg crops` of the four indoor training scans, seed 2026,
#      6 pairs per scan, drawn overlap 0.2-0.5, each crop rotated <= 30 deg, 2.5 cm;
#   2. runs `cotreg eval --table` for every (OT setting, fine extraction) candidate with the
#      matchers cot and mnn (RANSAC only, #samples 5000 / 1000 / 250 / 100 / 50);
#   3. prints every candidate's mean COT IR, registrations and model time, drops those slower
#      than COST_CAP x the paper setting's model time, and prints the pick (highest mean COT IR).
#
# Usage: scripts/tune_inference.sh [MODEL] [DATA_ROOT] [OUT]
#   defaults: models/cotreg-cpu-small-v1.bin ../shared/data tune_inference
# env: THREADS (1), COST_CAP (10), CANDIDATES_EXTRA (one more "name extraction json"),
#      ONLY (a bash regex on "name.extraction": run only the candidates it matches, e.g.
#      ONLY='^(paper|tau-.*)\.union$' for the tau grid; the paper setting is the cost baseline),
#      COTREG_BIN (build/cotreg). Each eval resumes from its pairs.jsonl, so a rerun only does
#      what is missing. About an hour on one thread for v1 (results do not depend on THREADS).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODEL=${1:-$ROOT/models/cotreg-cpu-small-v1.bin}
DATA=${2:-$ROOT/../shared/data}
OUT=${3:-tune_inference}
THREADS=${THREADS:-1}
COST_CAP=${COST_CAP:-10}
BIN=${COTREG_BIN:-$ROOT/build/cotreg}
# Candidates: "name extraction override-json". The tau grid (marginal KL weight of each level)
# was added after the first grid showed on this set that the fine level's tau matters
# (docs/decisions.md, amendment 2).
CANDIDATES=(
  "paper union "
  "coarse-eps0.01 union {\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.01 union {\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.05 union {\"coarse_ot\": {\"eps\": 0.05, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.05, \"n_inner\": 1000}}"
  "paper mutual "
  "coarse-eps0.01 mutual {\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.01 mutual {\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.01, \"n_inner\": 1000}}"
  "eps0.05 mutual {\"coarse_ot\": {\"eps\": 0.05, \"n_inner\": 1000}, \"fine_ot\": {\"eps\": 0.05, \"n_inner\": 1000}}"
)
for ct in 0.01 0.05 0.2 1; do
  for ft in 0.02 0.05 0.2; do
    CANDIDATES+=("tau-c$ct-f$ft union {\"coarse_ot\": {\"tau\": $ct}, \"fine_ot\": {\"tau\": $ft}}")
  done
done
# The converged setting (eps 1e-3, inner loops to a 1e-6 residual) took ~60x the paper setting's
# time on v1 and cannot pass the cap; add it with
#   CANDIDATES_EXTRA='converged union {"coarse_ot": {"n_inner": 20000, "inner_tol": 1e-6}, "fine_ot": {"n_inner": 20000, "inner_tol": 1e-6}}'
[ -n "${CANDIDATES_EXTRA:-}" ] && CANDIDATES+=("$CANDIDATES_EXTRA")
mkdir -p "$OUT"
S=$DATA/single_scans_unposed
[ -f "$OUT/crops/pairs.txt" ] || "$BIN" crops "$S/scannet_scene0000_00_recon.ply" "$S/sunrgbd_000017_view.ply" \
  "$S/vigohome_bathroom_upstairs.ply" "$S/vigohome_livingroom_downstairs.ply" \
  --out "$OUT/crops" --per-scan 6 --seed 2026 --overlap-min 0.2 --overlap-max 0.5 --max-rotation-deg 30 --voxel 0.025
NAMES=()
for c in "${CANDIDATES[@]}"; do
  read -r name fx ov <<< "$c"
  ov=${c#"$name $fx"}; ov=${ov# }
  [ -n "${ONLY:-}" ] && ! [[ "$name.$fx" =~ $ONLY ]] && continue
  args=(--fine-extraction "$fx")
  [ -n "$ov" ] && args+=(--ot-override "$ov")
  echo "[tune] $name / $fx" >&2
  OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=$THREADS "$BIN" eval "$OUT/crops/pairs.txt" --table --model "$MODEL" \
    --samples-list 5000 1000 250 100 50 --matchers cot mnn --estimators ransac --no-fpfh \
    --out "$OUT/$name.$fx" "${args[@]}" > "$OUT/$name.$fx.log" 2>&1
  NAMES+=("$name.$fx")
done
python3 - "$OUT" "$COST_CAP" "${NAMES[@]}" <<'PY'
import json, sys
out, cap = sys.argv[1], float(sys.argv[2])
rows = []
for run in sys.argv[3:]:
        name, fx = run.rsplit(".", 1)
        j = json.load(open("%s/%s/table.json" % (out, run)))
        for g in j["groups"]:
            for m in g["methods"]:
                bs = m["by_samples"]
                ir = [100 * b["inlier_ratio"] for b in bs]
                rows.append(dict(setting=name, fx=fx, method=m["method"].replace("cotreg-", ""), ir=ir,
                                 mean=sum(ir) / len(ir), reg=[b["estimators"]["ransac"]["succeeded"] for b in bs],
                                 pairs=m["pairs"], model_s=m["model_s"], cp=m.get("coarse_precision", -1)))
base = [r for r in rows if r["setting"] == "paper" and r["fx"] == "union" and r["method"] == "cot"]
base_s = base[0]["model_s"] if base else None
print("setting | fine extraction | matcher | IR (%) at 5000/1000/250/100/50 | mean IR | registered (RMSE < 0.2 m) | model s/pair | within cap")
for r in rows:
    ok = base_s is None or r["model_s"] <= cap * base_s
    r["ok"] = ok
    print("%s | %s | %s | %s | %.1f | %s of %d | %.2f | %s" % (r["setting"], r["fx"], r["method"], "/".join("%.1f" % x for x in r["ir"]),
          r["mean"], "/".join(map(str, r["reg"])), r["pairs"], r["model_s"], "yes" if ok else "no"))
cands = [r for r in rows if r["method"] == "cot" and r["ok"]]
best = max(cands, key=lambda r: r["mean"])
print("pick: setting %s, fine extraction %s (mean COT IR %.1f %%)" % (best["setting"], best["fx"], best["mean"]))
PY
