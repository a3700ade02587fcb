#!/usr/bin/python3
"""The peer's KPConv-like PyTorch op (../shared/peers/torch_blocks_bench.py::bench_kpconv) at the
shapes of issue 5 that the peer script does not expose (neighbours and channels are fixed to
16 and 64 there). Same inputs recipe (surface patch at constant density, kNN via scipy, sigma =
median kNN radius / 2.5, 15 kernel points), same formula, same timing helper (time_block, imported
from the peer script), in the current process: the caller sets OMP_NUM_THREADS,
OMP_WAIT_POLICY=PASSIVE and the malloc thresholds (scripts/bench_kpconv.sh does).

  /usr/bin/python3 kpconv/bench/torch_kpconv_shapes.py --threads 1 --sizes 4096,16384 \
      --neighbours 38 --channels 64,128
Prints one JSON object as its last line.
"""
import argparse
import json
import os
import sys

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peers", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                    "..", "..", "..", "shared", "peers"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sizes", default="4096,16384")
    ap.add_argument("--neighbours", type=int, default=38)
    ap.add_argument("--channels", default="64,128")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    args = ap.parse_args()
    sys.path.insert(0, os.path.abspath(args.peers))
    import torch
    import torch_blocks_bench as peer
    from scipy.spatial import cKDTree

    torch.set_num_threads(args.threads)
    K = 15
    rows = []
    for n in [int(v) for v in args.sizes.split(",")]:
        rng = np.random.default_rng(0)
        xy = rng.random((n, 2)) * np.sqrt(n / 4096.0) * 2.0
        z = 0.2 * np.sin(3 * xy[:, 0]) * np.cos(2 * xy[:, 1])
        pts_np = np.concatenate([xy, z[:, None]], axis=1).astype(np.float32)
        dist, idx_np = cKDTree(pts_np).query(pts_np, k=args.neighbours)
        radius = float(np.median(dist[:, -1]))
        sigma = radius / 2.5
        pts = torch.from_numpy(pts_np)
        idx = torch.from_numpy(idx_np.astype(np.int64))
        kp = torch.from_numpy(peer.kernel_points(K, radius))
        for c in [int(v) for v in args.channels.split(",")]:
            W = torch.nn.Parameter(torch.randn(K * c, c) / np.sqrt(K * c))
            x = torch.randn(n, c, requires_grad=True)

            def fwd(feats, W=W, n=n, c=c):
                rel = pts[idx] - pts[:, None, :]
                diff = rel[:, :, None, :] - kp[None, None, :, :]
                dist_k = torch.sqrt((diff * diff).sum(-1) + 1e-12)
                w = torch.clamp(1.0 - dist_k / sigma, min=0.0)
                nb = feats[idx]
                wf = torch.matmul(w.transpose(1, 2), nb)
                return wf.reshape(n, K * c) @ W

            r = peer.time_block(lambda: (x,), fwd, [W, x], args.warmup, args.repeats, torch)
            r["config"] = {"N": n, "neighbours": args.neighbours, "kernel_points": K, "Cin": c, "Cout": c,
                           "radius": round(radius, 5), "sigma": round(sigma, 5)}
            r["threads"] = torch.get_num_threads()
            rows.append(r)
            print("torch threads=%d N=%d H=%d C=%d fwd %.1f ms fwd+bwd %.1f ms" % (
                args.threads, n, args.neighbours, c, r["fwd_median_ms"], r["fwdbwd_median_ms"]), flush=True)
    print(json.dumps({"script": "torch_kpconv_shapes", "torch": torch.__version__,
                      "blas_loaded": peer.loaded_blas(), "results": rows}))


if __name__ == "__main__":
    main()
