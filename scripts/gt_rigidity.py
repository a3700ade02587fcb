#!/usr/bin/env python3
"""How far the ground-truth transforms in a data folder are from rigid.

For every .txt / .log file under DATA (default ../shared/data) it finds the 4x4 transforms the
cotreg readers would read (a line ending in 16 numbers whose last row is 0 0 0 1, or four lines
of four numbers ending in 0 0 0 1) and prints the largest deviation per file, worst first: the
largest of |R^T R - I| (entrywise), |det R - 1| and the last row's distance from 0 0 0 1, the
quantity `transform_rigid_deviation` computes and `transform_expect_rigid` bounds by 1e-2
(docs/decisions.md, "Ground truth must be rigid"). Pure Python, no numpy.

Usage: scripts/gt_rigidity.py [DATA] [--all]   (--all: every file, else the 20 worst)
"""
import glob
import os
import sys


def deviation(T):
    R = [row[:3] for row in T[:3]]
    worst = 0.0
    for i in range(3):
        for j in range(3):
            rtr = sum(R[k][i] * R[k][j] for k in range(3))
            worst = max(worst, abs(rtr - (1.0 if i == j else 0.0)))
    det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
           - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
           + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
    last = max(abs(a - b) for a, b in zip(T[3], (0.0, 0.0, 0.0, 1.0)))
    return max(worst, abs(det - 1.0), last)


def numbers(tokens):
    try:
        return [float(t) for t in tokens]
    except ValueError:
        return None


def transforms(path):
    try:
        with open(path) as f:
            lines = [l.split() for l in f if l.strip() and not l.startswith("#")]
    except (OSError, UnicodeDecodeError):
        return []
    out, block = [], []
    for tok in lines:
        v = numbers(tok[-16:]) if len(tok) >= 16 else None
        if v and abs(v[15] - 1) < 1e-6 and all(abs(x) < 1e-6 for x in v[12:15]):
            out.append([v[0:4], v[4:8], v[8:12], v[12:16]])
        row = numbers(tok) if len(tok) == 4 else None
        block = block + [row] if row else []
        if len(block) == 4:
            if block[3] == [0.0, 0.0, 0.0, 1.0]:
                out.append(block)
            block = []
    return out


def main():
    args = [a for a in sys.argv[1:] if a != "--all"]
    root = args[0] if args else os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")
    rows = []
    for path in sorted(glob.glob(os.path.join(root, "**", "*.txt"), recursive=True)
                       + glob.glob(os.path.join(root, "**", "*.log"), recursive=True)):
        if "overlap" in os.path.basename(path) or os.path.basename(path) == "README.md":
            continue
        ts = transforms(path)
        if ts:
            rows.append((max(deviation(T) for T in ts), len(ts), os.path.relpath(path, root)))
    rows.sort(key=lambda r: -r[0])
    print("deviation  transforms  file")
    for d, n, p in rows if "--all" in sys.argv else rows[:20]:
        print("%9.2e  %10d  %s" % (d, n, p))


if __name__ == "__main__":
    main()
