"""SymPy check of the radial/orthogonal split of V-dot used by the block builders.

V = zeta^T (P (x) I3) zeta, zeta = [S/||S||^(1/2); S; Z].  We differentiate V
symbolically along the closed loop (44) (``closed_loop.symbolic_rhs``), then
evaluate in the frame u = S/||S|| = e1 (no loss of generality: V and (44) are
rotation-equivariant), and compare with the builder's forms

    V-dot + (alpha1/s + alpha2)(V - 1) + (tau1/s + tau2 + tau3 s + tau4 s^2)(L^2 - ||xi||^2)
      == (1/s) x^T Qw x + x^T Qu x + (1/s) y^T Pi_w y + y^T Pi_u y

with x = (1, s, s^2, a, b, s b), y = (||Z_perp||, .) taken along the Z_perp
direction (xi_perp split into its parts along and across Z_perp).
"""
from __future__ import annotations

import sympy as sp

from gainsynth.closed_loop import symbolic_rhs
from gainsynth.families._blocks import ellipsoid_forms


def split_residual():
    """Return the simplified difference (0 when the split is exact)."""
    S = sp.Matrix(sp.symbols("s1:4", real=True))
    Z = sp.Matrix(sp.symbols("z1:4", real=True))
    xi = sp.Matrix(sp.symbols("x1:4", real=True))
    k = sp.symbols("k1:5", positive=True)
    p = sp.symbols("p11 p12 p13 p22 p23 p33", real=True)
    P = [[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]]
    a1, a2, L2 = sp.symbols("alpha1 alpha2 L2", positive=True)
    tau = sp.symbols("tau1:5", nonnegative=True)
    n = sp.sqrt((S.T * S)[0, 0])
    zeta = [S / sp.sqrt(n), S, Z]
    Vexpr = sum(P[i][j] * (zeta[i].T * zeta[j])[0, 0] for i in range(3) for j in range(3))
    dS, dZ = symbolic_rhs(S, Z, xi, k)
    Vdot = sum(sp.diff(Vexpr, S[i]) * dS[i] + sp.diff(Vexpr, Z[i]) * dZ[i] for i in range(3))
    # frame u = e1, Z_perp along e2
    s, a, zp, b, c, d = sp.symbols("s a zp b c d", real=True)
    s = sp.Symbol("s", positive=True)
    sub = {S[0]: s**2, S[1]: 0, S[2]: 0, Z[0]: a, Z[1]: zp, Z[2]: 0, xi[0]: b, xi[1]: c, xi[2]: d}
    lhs = (Vdot + (a1 / s + a2) * (Vexpr - 1)
           + (tau[0] / s + tau[1] + tau[2] * s + tau[3] * s**2) * (L2 - (xi.T * xi)[0, 0])).subs(sub)
    Qw, Qu, Piw, Piu = ellipsoid_forms(k, L2, a1, a2, P, tau)
    x = [1, s, s**2, a, b, s * b]
    qf = lambda Q, v: sum(Q[i][j] * v[i] * v[j] for i in range(len(v)) for j in range(len(v)))  # noqa
    y = [zp, c]
    # dropped (sound) orthogonal S-procedure parts: -(tau3 s + tau4 s^2)||xi_perp||^2, and
    # the part of xi_perp across Z_perp: -(tau1/s + tau2) d^2
    rhs = (qf(Qw, x) / s + qf(Qu, x) + qf(Piw, y) / s + qf(Piu, y)
           - (tau[2] * s + tau[3] * s**2) * (c**2 + d**2) - (tau[0] / s + tau[1]) * d**2)
    return sp.simplify(sp.expand(lhs - rhs))


def check_split() -> bool:
    return split_residual() == 0
