#!/usr/bin/env python3
"""Could the coupled solver form H only where the next kernel can matter? A measurement.

    /usr/bin/python3 scripts/ot_lazy_h_bound.py BUNDLE [--window 210]

BUNDLE: a peer bundle (scripts/bench_ot.sh leaves them in $OUT/n$N). Runs Algorithm 1 as the
numpy reference does (../shared/peers/pot_coupled_ot.py, --variant paper, the bundle's inputs and
the paper's defaults) and records every outer step's kernel and inner-loop potentials. Then, per
outer step k >= 1, it counts the entries (i, j) whose kernel term log_K_ij + potential comes
within WINDOW of its row's (column's) maximum in some half-step - the entries the screened LSE
keeps as candidates (50 + 2 x 80 = 210, ot/lse_screen.h) and so the only ones whose H the step
needs:
  * exact: with the true H (what the solver needs at least);
  * H >= 0: for entries whose H is not formed, an upper bound of log_K from H >= 0, carried
    through the later steps as it would be (once left out, an entry's log plan is only bounded);
  * Cauchy-Schwarz: the same with H_kl >= (sqrt(a_k) - sqrt(b_l))^2, a = (Cp o Cp)^T r,
    b = (Cq o Cq)^T c (from |<Cp_k, G Cq_l>| <= sqrt(a_k b_l)).
A lazy H step needs the bounded entries to stay out of the candidates; the counts say whether
any cheap bound keeps them out.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "peers"))
import pot_coupled_ot as P  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bundle")
    ap.add_argument("--window", type=float, default=210.0)
    args = ap.parse_args()
    b = P.load_bundle(args.bundle)
    Cpq, Cp, Cq, mu, nu = b["Cpq"], b["Cp"], b["Cq"], b["mu"], b["nu"]
    eps, tau, n_inner, n_o = 1e-3, 5.0, 100, 20
    N, M = Cpq.shape
    rho = tau / (tau + eps)
    log_mu, log_nu = np.log(mu), np.log(nu)
    logG = log_mu[:, None] + log_nu[None, :]
    G = np.outer(mu, nu)
    lu, lv = np.zeros(N), np.zeros(M)
    H = P.gw_h(Cp, Cq, G)
    steps = []  # per outer step: (kernel, hx H / eps, CS lower bound x hx / eps, start v, half-steps)
    for k in range(n_o + 1):
        hx = k / n_o
        r, c = G.sum(1), G.sum(0)
        a, bb = (Cp * Cp).T @ r, (Cq * Cq).T @ c
        lb = np.maximum((np.sqrt(a)[:, None] - np.sqrt(bb)[None, :]) ** 2 - 1e-12 * (a[:, None] + bb[None, :]), 0)
        Mk = logG - (Cpq + hx * H) / eps
        v_start = lv.copy()
        half = []
        for t in range(n_inner):
            if t % 2 == 0:
                lu = P.uv_half_step(log_mu, P.lse_floored(Mk + lv[None, :], 1), rho)
                half.append((0, lu.copy()))
            else:
                lv = P.uv_half_step(log_nu, P.lse_floored(Mk + lu[:, None], 0), rho)
                half.append((1, lv.copy()))
        steps.append((Mk, hx * H / eps, hx * lb / eps, v_start, half))
        logG = (lu[:, None] + lv[None, :]) + Mk
        G = np.exp(logG)
        H = P.gw_h(Cp, Cq, G)

    def needed(excess_of):
        acc = np.zeros((N, M))  # how far the bounded log plan lies above the true one
        counts = []
        for k in range(1, n_o + 1):
            Mk, _, _, v, half = steps[k]
            U = Mk + acc + excess_of(k)
            need = np.zeros((N, M), bool)
            u = None
            for side, vec in half:
                if side == 0:
                    need |= (U + v[None, :]) >= (Mk + v[None, :]).max(1, keepdims=True) - args.window
                    u = vec
                else:
                    need |= (U + u[:, None]) >= (Mk + u[:, None]).max(0, keepdims=True) - args.window
                    v = vec
            counts.append(int(need.sum()))
            acc = acc + excess_of(k)
        return counts

    print(f"N = {N}, M = {M} ({N * M} entries); entries whose H outer step k needs, k = 1 .. {n_o}:")
    print("exact:          ", needed(lambda k: 0.0))
    print("H >= 0:         ", needed(lambda k: steps[k][1]))
    print("Cauchy-Schwarz: ", needed(lambda k: steps[k][1] - steps[k][2]))


if __name__ == "__main__":
    main()
