"""Certify latency: compiled Clarabel conic data vs a naive baseline, side by side in one run.

    python benchmarks/bench_certify.py [n] [k1 k2 k3 k4]

Warm: median over n calls of ``EllipsoidFamily().certify`` (compiled conic data cached per
process, one exact re-check at the end).  Naive baseline: a fresh CVXPY problem per solve in
the unreduced 9x9 form (every block Kronecker-expanded with I3), the same number of solves as the
warm certify used (measured per solve on 3 fresh problems, then scaled); the naive time excludes
the exact re-check, so the ratio is conservative.  Prints the machine load (``os.getloadavg``).
"""
import os
import statistics
import sys
import time

import numpy as np

from gainsynth.families import ellipsoid as E
from gainsynth.gains import Disturbance, Gains


def naive_solve(nz, a1, a2, level):
    import cvxpy as cp
    from gainsynth.families.ellipsoid_core import X_EXPS_ELLIPSOID, combine, ellipsoid_blocks, multiplier_basis
    B = multiplier_basis(X_EXPS_ELLIPSOID)
    dz = (2.0, float(4 * nz.d2), 1.0)
    Pt = cp.Variable((3, 3), symmetric=True); c = cp.Variable(len(B)); tau = cp.Variable(4); lam = cp.Variable()
    P = [[Pt[i, j] / (dz[i] * dz[j]) for j in range(3)] for i in range(3)]
    cl = [c[i] for i in range(len(B))]
    bl = ellipsoid_blocks(tuple(float(x) for x in nz.kappa), 1.0, a1, a2, P, [tau[i] for i in range(4)],
                          combine(B, cl, 0), combine(B, cl, 1), scale=(1, 2, dz[1], 1, 1, 2))
    cons = []
    I3 = np.eye(3)
    for _, (M, _) in bl.items():
        Em = cp.bmat([[cp.reshape(e if isinstance(e, cp.Expression) else cp.Constant(float(e)), (1, 1), order="C")
                       for e in row] for row in M])
        K = cp.kron((Em + Em.T) / 2, I3)
        cons.append(-K - lam * np.eye(K.shape[0]) >> 0)
    e3 = np.zeros((3, 1)); e3[2] = 1
    cons += [cp.kron(Pt, I3) >> lam * np.eye(9), tau >= 0, cp.abs(c) <= 1e4, cp.trace(Pt) <= 1e4, lam <= 1,
             cp.bmat([[np.array([[level]]), e3.T], [e3, Pt]]) >> 0]
    pr = cp.Problem(cp.Maximize(lam), cons)
    pr.solve(solver="CLARABEL")
    return pr.solver_stats.solve_time


def main(n=15, k=(30, 1, 0.5, 0.001)):
    g, d = Gains(*k), Disturbance()
    fam = E.EllipsoidFamily()
    t = time.perf_counter()
    fam.certify(g, d)  # warm-up: compiles the conic data once per process
    compile_s = time.perf_counter() - t
    lat, share, nsol, zs = [], [], [], []
    for _ in range(n):
        t = time.perf_counter()
        r = fam.certify(g, d)
        dt = time.perf_counter() - t
        lat.append(dt)
        share.append(r.evidence["solver_seconds"] / dt)
        nsol.append(r.evidence["n_solves"])
        zs.append(r.evidence["bounds"]["Z_norm"])
    warm = statistics.median(lat)
    per = int(statistics.median(nsol))
    nz = E.Normalisation.of(g, d.L)
    t = time.perf_counter()
    m = 3
    for _ in range(m):
        naive_solve(nz, float(nz.kappa[2]) * 0.8, 0.0, 1.05 ** 2)
    naive_per_solve = (time.perf_counter() - t) / m
    naive = naive_per_solve * per
    print("command: python benchmarks/bench_certify.py", n, *k)
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    print(f"first call (compiles conic data): {compile_s * 1e3:.0f} ms")
    print(f"warm certify (compiled Clarabel data): median {warm * 1e3:.1f} ms over {n} "
          f"(min {min(lat) * 1e3:.1f}, max {max(lat) * 1e3:.1f}), {per} solves, "
          f"Clarabel share {statistics.median(share):.0%}, Z bound {min(zs):.4f}..{max(zs):.4f}, "
          f"form {r.evidence['form']}")
    print(f"naive (fresh CVXPY problem per solve, 9x9/18x18 Kronecker form): {naive * 1e3:.1f} ms per gain "
          f"set ({naive_per_solve * 1e3:.1f} ms/solve measured on {m} solves x {per})")
    print(f"speed-up: {naive / warm:.1f}x")


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 15
    k = tuple(float(x) for x in sys.argv[2:6]) if len(sys.argv) > 5 else (30, 1, 0.5, 0.001)
    main(n, k)
