#!/usr/bin/python3
"""Writes the 3DMatch validation pairs with their rotation reduced to a chosen residual.

Each source fragment is turned by A = Rr^T R (R its ground-truth rotation, Rr a rotation of
RESIDUAL_DEG about a random axis, seeded), so the pair's ground truth becomes [Rr | t]: the same
overlap and translation, only RESIDUAL_DEG of rotation left. Evaluating a model on these lists
(`cotreg eval OUT/pairs_rRESIDUAL.txt --table --model M`) measures how much rotation its features
bridge, apart from overlap. Diagnostic only: the lists use the ground truth to build them.

Usage: scripts/rotation_residual_pairs.py DATA_3DMATCH OUT RESIDUAL_DEG [RESIDUAL_DEG ...]
  e.g. scripts/rotation_residual_pairs.py ../shared/data/3dmatch rotdiag 0 45 60
numpy only; reads and writes binary little-endian PLY with float x y z (the folder's format).
"""
import os
import sys

import numpy as np


def read_ply_xyz(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii")
    assert "binary_little_endian" in header, path + ": expected binary little-endian PLY"
    n = int([l for l in header.splitlines() if l.startswith("element vertex")][0].split()[2])
    props = [l.split()[2] for l in header.splitlines() if l.startswith("property")]
    assert props == ["x", "y", "z"], path + ": expected exactly float x y z, got %s" % props
    return np.frombuffer(data[end:end + 12 * n], dtype="<f4").reshape(n, 3).astype(np.float64)


def write_ply_xyz(path, P):
    header = "ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % len(P)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(P.astype("<f4").tobytes())
    os.replace(tmp, path)


def axis_angle(axis, deg):
    a = np.radians(deg)
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    data, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    lines = [l.split() for l in open(os.path.join(data, "pairs.txt")) if not l.startswith("#") and l.strip()]
    for residual in map(float, sys.argv[3:]):
        rng = np.random.default_rng(0)
        tag = "r%g" % residual
        listing = ["# cotreg pair list: SOURCE TARGET [T(16 values, row-major, p_target = T p_source)]"]
        for l in lines:
            scene, t, s, bench = l[0], l[1], l[2], l[3]
            T = np.array(list(map(float, l[7:23]))).reshape(4, 4)
            frag = os.path.join(os.path.abspath(data), "fragments", scene)
            ax = rng.normal(size=3)
            ax /= np.linalg.norm(ax)
            Rr = axis_angle(ax, residual)
            A = Rr.T @ T[:3, :3]  # p_s' = A p_s, so p_t = R p_s + t = Rr p_s' + t
            src = os.path.join(os.path.abspath(out), "src_%s_%s_%s_%s.ply" % (bench, s, t, tag))
            write_ply_xyz(src, read_ply_xyz(os.path.join(frag, "cloud_bin_%s.ds025.ply" % s)) @ A.T)
            Tn = np.eye(4)
            Tn[:3, :3] = Rr
            Tn[:3, 3] = T[:3, 3]
            listing.append("%s %s %s" % (src, os.path.join(frag, "cloud_bin_%s.ds025.ply" % t),
                                         " ".join("%.10e" % v for v in Tn.reshape(-1))))
        with open(os.path.join(out, "pairs_%s.txt" % tag), "w") as f:
            f.write("\n".join(listing) + "\n")
        print("wrote %s/pairs_%s.txt (%d pairs)" % (out, tag, len(lines)))


if __name__ == "__main__":
    main()
