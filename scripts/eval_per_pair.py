#!/usr/bin/python3
"""Per-pair readout of a `cotreg eval --table` run: for each pair and method, the inlier ratio (%)
at every #samples and the official success (1/0) of each RANSAC cell, e.g.
  0 cotreg-cot: IR 11.6/13.8/24.2/29.8/30.8 RR 11111 | cotreg-mnn: ...
Usage: scripts/eval_per_pair.py DIR   (reads DIR/pairs.jsonl; standard library only)
"""
import json
import sys

if len(sys.argv) != 2:
    sys.exit(__doc__)
for line in list(open(sys.argv[1] + "/pairs.jsonl"))[1:]:
    d = json.loads(line)
    if "error" in d:
        print(d["index"], "error:", d["error"])
        continue
    row = []
    for m in d["methods"]:
        irs = "/".join("%.1f" % (100 * c["inlier_ratio"]) for c in m["cells"])
        rr = "".join("1" if c["estimates"][0]["success"] else "0" for c in m["cells"])
        row.append("%s: IR %s RR %s" % (m["method"], irs, rr))
    print(d["index"], d.get("group", ""), " | ".join(row))
