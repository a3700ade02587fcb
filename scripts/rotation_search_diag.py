#!/usr/bin/python3
"""Diagnoses a rotation search (`cotreg eval ... --table --rotation-search G`).

For every pair and learned row of DIR/pairs.jsonl: the chosen hypothesis, its selection inliers
and pose error against the ground truth, and every hypothesis whose selection pose is near the
truth (RRE < 15 deg and RTE < 0.3 m) with its inliers. So it tells a selection failure (a near
pose exists but lost on inliers) from a feature failure (no hypothesis gives one).

Usage: scripts/rotation_search_diag.py DIR PAIRS
  PAIRS: the ground truth in record order, any file whose non-comment lines end with the 16
  values of T (a 3DMatch-layout pairs.txt or a cotreg pair list). numpy only.
"""
import json
import sys

import numpy as np


def rre_deg(Ra, Rb):
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    out, pairs = sys.argv[1], sys.argv[2]
    gts = []
    for line in open(pairs):
        if line.startswith("#") or not line.strip():
            continue
        gts.append(np.array([float(v) for v in line.split()[-16:]]).reshape(4, 4))
    records = [json.loads(l) for l in open(out + "/pairs.jsonl")][1:]
    for r in records:
        if "error" in r:
            print("pair %d: error %s" % (r["index"], r["error"]))
            continue
        T_gt = gts[r["index"]]
        for m in r["methods"]:
            if "hypothesis" not in m:
                continue
            inl, poses = m["hypothesis_inliers"], [np.array(t).reshape(4, 4) for t in m["hypothesis_T"]]
            err = [(rre_deg(T[:3, :3], T_gt[:3, :3]), float(np.linalg.norm(T[:3, 3] - T_gt[:3, 3]))) for T in poses]
            near = [k for k, (a, t) in enumerate(err) if a < 15 and t < 0.3]
            k = m["hypothesis"]
            verdict = "chosen is near" if k in near else ("selection failure" if near else "no near hypothesis")
            print("pair %d %s %s: chosen %d (inliers %d, RRE %.1f deg, RTE %.2f m); near: %s; max inliers elsewhere %d -> %s" % (
                r["index"], r.get("group", ""), m["method"], k, inl[k], err[k][0], err[k][1],
                ", ".join("%d (%d inl)" % (j, inl[j]) for j in near) or "none",
                max([v for j, v in enumerate(inl) if j != k] or [0]), verdict))


if __name__ == "__main__":
    main()
