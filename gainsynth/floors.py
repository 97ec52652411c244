"""Proven lower limits on what any certificate for the loop (44) can claim.

* ||Z||: with the admissible constant disturbance xi = -L e the point
  (S, Z) = (0, L e) is an equilibrium, hence inside every attracting
  invariant set: no ultimate bound on ||Z|| can be below L.
* ||S||: :func:`proven_floor_S` (a sign flip of that disturbance).

The ratio certified / floor is a *proven* tightness factor: no certificate,
however clever, can do better than the floor.
"""
from __future__ import annotations

import math


def proven_floor_Z(L: float) -> float:
    """No ultimate bound on ||Z|| can be below L (see module docstring)."""
    return float(L)


def proven_floor_S(L: float, k1: float, k2: float, k3: float, k4: float, n_T: int = 60,
                   n_quad: int = 400) -> float:
    """A proven lower bound on every certified ultimate bound of ||S|| for these gains.

    Argument (docs/theory-sound.md, "A proven floor"): under the admissible
    constant disturbance xi = -L e the point (S, Z) = (0, L e) is an
    equilibrium, so it lies in every attracting invariant set.  Flip xi to
    +L e there.  On [0, T]: s <= 2 L T (since s' <= z + L <= 2L while z <= L),
    z >= L - (k3 + k4 2LT) T =: L - c, hence s' >= g(s) = 2L - c - k1 s^(1/2) - k2 s.
    By comparison, s reaches s1 within T whenever int_0^{s1} ds/g(s) <= T
    (g decreasing, so the right-endpoint Riemann sum bounds the integral from
    above).  Every certificate must therefore allow ||S|| >= s1; we return the
    best s1 over a grid of T.  Each gain enters monotonically (larger gains give
    a smaller floor), so over a box of gains use the upper corners.
    """
    best = 0.0
    T_hi = 2 * L / max(k3, 1e-300)  # beyond this c >= 2L and g < 0 everywhere
    for i in range(1, n_T + 1):
        T = T_hi * i / (n_T + 1)
        c = (k3 + k4 * 2 * L * T) * T
        top = 2 * L - c
        if top <= 0:
            continue
        # s* solves k1 sqrt(s) + k2 s = top; search s1 in (0, s*)
        if k2 > 0:
            r = (-k1 + math.sqrt(k1 * k1 + 4 * k2 * top)) / (2 * k2)
        else:
            r = top / k1
        s_star = r * r
        lo, hi = 0.0, s_star
        for _ in range(40):           # bisection on s1: time-to-reach(s1) <= T ?
            s1 = 0.5 * (lo + hi)
            h = s1 / n_quad
            t_up = 0.0
            ok = True
            for j in range(1, n_quad + 1):
                g = top - k1 * math.sqrt(j * h) - k2 * j * h
                if g <= 0:
                    ok = False
                    break
                t_up += h / g
            if ok and t_up <= T:
                lo = s1
            else:
                hi = s1
        best = max(best, lo)
    return best
