#!/usr/bin/python3
"""Can POT run the equal-work Sinkhorn of scripts/bench_ot.sh in float32?

The same kind of problem as the peer bundle (pot_coupled_ot.py): L2-normalised Gaussian features
(N x 256, seed 0), Cpq = |f_i - g_j|, overlap-like marginals in [0.2, 1]; POT's
ot.unbalanced.sinkhorn_unbalanced, method "sinkhorn", eps 0.01, tau 5, 1000 iterations with
stopThr 0, once with float64 inputs and once with float32. Prints the time per iteration (best
of REPEATS calls), the plan's dtype and mass, and any warning. docs/benchmarks.md, ot/, "Session 25".

    OPENBLAS_NUM_THREADS=1 scripts/pot_dtype_check.py [N ...]     (default 256 512 1024)
"""
import os
import sys
import time
import warnings

import numpy as np
import ot

REPEATS = int(os.environ.get("REPEATS", "3"))


def problem(n, rng):
    f = rng.standard_normal((n, 256))
    g = rng.standard_normal((n, 256))
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    C = np.sqrt(np.maximum(2.0 - 2.0 * f @ g.T, 0.0))
    return C, rng.uniform(0.2, 1.0, n), rng.uniform(0.2, 1.0, n)


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [256, 512, 1024]
    print("| N | dtype | POT per iteration | plan dtype | plan mass | warnings |")
    print("|---|---|---|---|---|---|")
    for n in sizes:
        C, mu, nu = problem(n, np.random.default_rng(0))
        for dt in (np.float64, np.float32):
            best, G, msgs = float("inf"), None, set()
            for _ in range(REPEATS):
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    t0 = time.perf_counter()
                    G = ot.unbalanced.sinkhorn_unbalanced(mu.astype(dt), nu.astype(dt), C.astype(dt), 0.01, 5.0,
                                                          method="sinkhorn", numItermax=1000, stopThr=0)
                    best = min(best, time.perf_counter() - t0)
                msgs |= {str(w.message).split("\n")[0][:60] for w in caught}
            print("| %d | %s | %.1f us | %s | %.4g | %s |" % (n, np.dtype(dt).name, best * 1e3, G.dtype, float(G.sum()),
                                                           "; ".join(sorted(msgs)) or "none"))


if __name__ == "__main__":
    main()
