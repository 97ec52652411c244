"""Certify latency: warm cached DPP problem vs a naive baseline, side by side.

    python benchmarks/bench_certify.py [n]

Baseline: a fresh CVXPY problem per solve, unreduced 9x9 form (blocks Kronecker-expanded
with I3, no radial reduction of the problem size is exploited: every block (x) I3), same
alpha/level schedule as the cached solver (one solve per point).
"""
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


def main(n=5):
    g, d = Gains(30, 1, 0.5, 0.001), Disturbance()
    fam = E.EllipsoidFamily()
    fam.certify(g, d)  # warm-up: compiles the cached problem once
    t = time.perf_counter(); solver_s = 0.0; nsol = 0
    for _ in range(n):
        r = fam.certify(g, d)
        solver_s += r.evidence["solver_seconds"]; nsol += r.evidence["n_solves"]
    warm = (time.perf_counter() - t) / n
    nz = E.Normalisation.of(g, d.L)
    per = nsol // n
    t = time.perf_counter(); s_naive = 0.0
    schedule = [(float(nz.kappa[2]) * 0.8, 0.0, 1.05 ** 2)] * min(per, 3)
    for a1, a2, lv in schedule:
        s_naive += naive_solve(nz, a1, a2, lv) or 0.0
    naive_per_solve = (time.perf_counter() - t) / len(schedule)
    naive = naive_per_solve * per
    print("command: python benchmarks/bench_certify.py", n)
    print(f"warm certify (cached DPP, reduced 6x6/2x2 blocks): {warm * 1e3:.1f} ms per gain set, "
          f"{per} solves, Clarabel share {solver_s / n / warm:.0%}")
    print(f"naive (fresh problem per solve, 9x9/18x18 Kronecker form): {naive * 1e3:.1f} ms per gain set "
          f"(estimated from {len(schedule)} solves x {per})")
    print(f"speed-up: {naive / warm:.1f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
