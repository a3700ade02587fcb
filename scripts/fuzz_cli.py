#!/usr/bin/python3
"""Mutation fuzzing of `cotreg register` end to end (reader, checks, voxel grid, FPFH path).

Writes a 2000-point cloud (every 20th point of ../shared/data/bunny/bun045.ply) in each input
format the CLI reads (binary / ascii PLY, ascii / binary PCD, NPY, KITTI .bin), then registers
RUNS mutated copies of each (byte flips in the header or body, truncation, inserted junk, header
numbers replaced by extreme values, a deleted header line) against the intact file. Every run
must exit 0 (the mutation left a valid cloud), 1 with an error message, or 3 (no pose); a
signal, another code, a silent exit 1 or a timeout is reported and the input kept in OUT as
bad_*. Prints the count per (format, exit code) and, with --show, the first error of each kind.
The libFuzzer targets in fuzz/ cover the parsers alone; this covers what the CLI does with them.

  scripts/fuzz_cli.py [--bin build/cotreg] [--data ../shared/data] [--runs 60] [--seed 0] [--out /tmp/cotreg_fuzz_cli] [--show]
"""
import argparse, io, os, random, re, subprocess, sys
import numpy as np

def writers():
    ply = b"ply\nformat %s 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    pcd = (b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH %d\nHEIGHT 1\n"
           b"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA %s\n")
    text = lambda P: b"".join(b"%.6f %.6f %.6f\n" % tuple(p) for p in P)
    def npy(P):
        b = io.BytesIO(); np.save(b, P.astype("<f4")); return b.getvalue()
    return {
        "ply": (".ply", lambda P: ply % (b"binary_little_endian", len(P)) + P.astype("<f4").tobytes()),
        "aply": (".ply", lambda P: ply % (b"ascii", len(P)) + text(P)),
        "pcd": (".pcd", lambda P: pcd % (len(P), len(P), b"ascii") + text(P)),
        "bpcd": (".pcd", lambda P: pcd % (len(P), len(P), b"binary") + P.astype("<f4").tobytes()),
        "npy": (".npy", npy),
        "bin": (".bin", lambda P: np.hstack([P, np.zeros((len(P), 1))]).astype("<f4").tobytes()),
    }

def mutate(b, rng):
    b = bytearray(b); hdr = min(len(b), 250); k = rng.randrange(6)
    if k == 0:
        for _ in range(rng.randint(1, 4)): b[rng.randrange(hdr)] = rng.randrange(256)
    elif k == 1:
        b = b[:rng.randrange(len(b))]
    elif k == 2:
        for _ in range(rng.randint(1, 50)): b[rng.randrange(len(b))] = rng.randrange(256)
    elif k == 3:
        i = rng.randrange(hdr); b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 10)))
    elif k == 4:
        ms = list(re.finditer(rb"\d+", bytes(b[:hdr])))
        if ms:
            m = rng.choice(ms)
            b[m.start():m.end()] = rng.choice([b"0", b"-1", b"99999999999", b"4294967296", b"1e9", b"2147483647", b"3"])
    else:
        lines = bytes(b[:hdr]).split(b"\n")
        if len(lines) > 2:
            del lines[rng.randrange(len(lines) - 1)]
            b = bytearray(b"\n".join(lines) + bytes(b[hdr:]))
    return bytes(b)

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="build/cotreg"); ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--runs", type=int, default=60); ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="/tmp/cotreg_fuzz_cli"); ap.add_argument("--show", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    raw = open(os.path.join(a.data, "bunny", "bun045.ply"), "rb").read()
    body = raw.index(b"end_header\n") + len(b"end_header\n")
    P = np.frombuffer(raw[body:], dtype="<f4").reshape(-1, 3)[::20].copy()
    rng = random.Random(a.seed); counts = {}; bad = 0; seen = set()
    for name, (ext, make) in writers().items():
        good = os.path.join(a.out, "good_" + name + ext); open(good, "wb").write(make(P))
        for t in range(a.runs):
            m = mutate(make(P), rng); path = os.path.join(a.out, "mutated_" + name + ext); open(path, "wb").write(m)
            try:
                r = subprocess.run([a.bin, "register", path, good, "--voxel", "0.01"], capture_output=True, timeout=60)
                rc, err = r.returncode, r.stderr.decode(errors="replace").strip().split("\n")
            except subprocess.TimeoutExpired:
                rc, err = "timeout", []
            counts[(name, rc)] = counts.get((name, rc), 0) + 1
            if rc not in (0, 1, 3) or (rc == 1 and not err[-1]):
                bad += 1; keep = os.path.join(a.out, "bad_%s_%d%s" % (name, t, ext)); open(keep, "wb").write(m)
                print("BAD", name, t, rc, err[-3:], "->", keep)
            elif a.show and rc == 1 and err[-1][:70] not in seen:
                seen.add(err[-1][:70]); print(name, err[-1][:200])
    print(" ".join("%s:%s=%d" % (n, rc, c) for (n, rc), c in sorted(counts.items(), key=str)))
    print("bad %d of %d" % (bad, sum(counts.values())))
    return 1 if bad else 0

if __name__ == "__main__":
    sys.exit(main())
