"""Proven lower limits on what any certificate for the loop (44) can claim.

* ||Z||: with the admissible constant disturbance xi = -L e the point
  (S, Z) = (0, L e) is an equilibrium, hence inside every attracting
  invariant set: no ultimate bound on ||Z|| can be below L.
* ||S||: :func:`proven_floor_S` (a sign flip of that disturbance).

The ratio certified / floor is a *proven* tightness factor: no certificate,
however clever, can do better than the floor.
"""
from __future__ import annotations



def proven_floor_Z(L: float) -> float:
    """No ultimate bound on ||Z|| can be below L (see module docstring)."""
    return float(L)


def proven_floor_S(L: float, k1: float, k2: float, k3: float, k4: float, n_T: int = 60,
                   n_grid: int = 4000) -> float:
    """A proven lower bound on every certified ultimate bound of ||S|| for these gains.

    Argument (docs/theory.md, section 6): under the admissible constant
    disturbance xi = -L e the point (S, Z) = (0, L e) is an equilibrium, so it
    lies in every attracting invariant set.  Flip xi to +L e there.  On [0, T]:
    s <= 2 L T (since s' <= z + L <= 2L while z <= L), z >= L - (k3 + k4 2LT) T =: L - c,
    hence s' >= g(s) = 2L - c - k1 s^(1/2) - k2 s.  By comparison, s reaches s_j within
    T whenever int_0^{s_j} ds/g(s) <= T; g decreases, so the right-endpoint Riemann sum on
    a uniform grid bounds the integral from above.  Every certificate must therefore allow
    ||S|| >= s_j; we return the best s_j over a grid of T.  Each gain enters monotonically
    (larger gains give a smaller floor), so over a box of gains use the upper corners.
    """
    import numpy as np

    T = (2 * L / k3) * np.arange(1, n_T + 1) / (n_T + 1)   # beyond 2L/k3, c >= 2L: g < 0
    c = (k3 + k4 * 2 * L * T) * T
    top = 2 * L - c
    keep = top > 0
    T, top = T[keep], top[keep]
    if T.size == 0:
        return 0.0
    # s* solves k1 sqrt(s) + k2 s = top: g > 0 on [0, s*)
    r = (-k1 + np.sqrt(k1 * k1 + 4 * k2 * top)) / (2 * k2) if k2 > 0 else top / k1
    h = (r * r) / n_grid                                  # one uniform grid per T
    s_grid = h[:, None] * np.arange(1, n_grid)[None, :]   # right endpoints, all < s*
    g = top[:, None] - k1 * np.sqrt(s_grid) - k2 * s_grid
    with np.errstate(divide="ignore"):
        step = np.where(g > 0, h[:, None] / np.where(g > 0, g, 1.0), np.inf)  # rounding at s*: stop
    t_up = np.cumsum(step, axis=1)                        # >= time for the comparison solution
    j = (t_up <= T[:, None]).sum(axis=1)                  # t_up is increasing: first j entries
    reached = np.where(j > 0, s_grid[np.arange(len(T)), np.maximum(j - 1, 0)], 0.0)
    return float(reached.max())
