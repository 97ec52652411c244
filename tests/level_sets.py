"""Test helper: points on a level set of a Lyapunov function (bisection along a ray)."""


def on_level(V, S, Z, level):
    """(t S, t Z) with V(t S, t Z) = level (to ~1e-18 relative in t), V increasing along the ray."""
    lo, hi = 0.0, 1.0
    while V(hi * S, hi * Z) < level:
        hi *= 2
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if V(mid * S, mid * Z) < level else (lo, mid)
    return hi * S, hi * Z
