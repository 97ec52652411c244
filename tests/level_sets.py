"""Test helpers: points on a level set of a Lyapunov function (bisection along a ray), and V and its
derivative along the loop (44) by central differences, independent of the LMIs."""
import math

import numpy as np

from gainsynth.closed_loop import rhs


def on_level(V, S, Z, level):
    """(t S, t Z) with V(t S, t Z) = level (to ~1e-18 relative in t), V increasing along the ray."""
    lo, hi = 0.0, 1.0
    while V(hi * S, hi * Z) < level:
        hi *= 2
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if V(mid * S, mid * Z) < level else (lo, mid)
    return hi * S, hi * Z


def V_of(P, S, Z):
    """V(S, Z) = zeta'(P (x) I3) zeta, zeta = [S/||S||^(1/2); S; Z]."""
    r = np.linalg.norm(S)
    z1 = S / math.sqrt(r) if r > 0 else np.zeros(3)
    zeta = [z1, S, Z]
    return sum(P[i, j] * zeta[i] @ zeta[j] for i in range(3) for j in range(3))


def vdot_worst(P, g, L, S, Z, h=1e-7):
    """V' by central differences along (44), xi = L grad_S V/|grad_S V| (V' is affine in xi)."""
    gS = np.array([(V_of(P, S + h * e, Z) - V_of(P, S - h * e, Z)) / (2 * h) for e in np.eye(3)])
    xi = L * gS / np.linalg.norm(gS)
    dS, dZ = rhs(S, Z, xi, g)
    eps = 1e-7 * max(1e-3, np.linalg.norm(S) ** 0.5)
    return (V_of(P, S + eps * dS, Z + eps * dZ) - V_of(P, S - eps * dS, Z - eps * dZ)) / (2 * eps)
