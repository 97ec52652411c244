"""Initial states of the cross-check batches (on and outside the level set {V = 1}, or a spread)."""
from __future__ import annotations

import math

import numpy as np

from gainsynth.gains import Gains
from gainsynth.simulation.claims import CertifiedBounds
from gainsynth.simulation.lyapunov import lyapunov_V, scale_to_level

__all__ = ["initial_states", "ultimate_states"]


def initial_states(gains: Gains, bounds: CertifiedBounds, *, quick: bool = True, seed: int = 0,
                   extra: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Initial states for the batch: on {V = 1} and outside (levels 4, 25) when P is given.

    Directions: S, Z aligned / opposed / orthogonal, pure S, pure Z, random ones, and
    ``extra`` (e.g. the worst boundary points of the pointwise check).  Without P a spread of
    states with ||S|| up to 1 and ||Z|| up to 3 L.

    Parameters
    ----------
    gains : Gains
        Unused (kept for the signature callers use).
    bounds : CertifiedBounds
    quick : bool
        Fewer directions and levels.
    seed : int
    extra : (S, Z) arrays, optional
        Further directions (with ``P``).

    Returns
    -------
    S0, Z0 : ndarray, shape (m, 3)
    tags : list of str
        A label per state.
    """
    rng = np.random.default_rng(seed + 7)
    e1, e2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    dg = np.ones(3) / math.sqrt(3.0)
    if bounds.P is not None:
        dirs = [(1e-2 * e1, -e1), (1e-2 * e1, e2), (np.zeros(3), dg), (dg, np.zeros(3))]
        if not quick:
            dirs += [(1e-2 * e1, e1), (1e-4 * dg, -dg), (1e-6 * e1, e2), (1.0 * e1, -e1),
                     (1e-3 * dg, e1 - e2)]
            for _ in range(8):
                dirs.append((10 ** rng.uniform(-5, 0) * rng.normal(size=3), rng.normal(size=3)))
        Sd = np.array([d[0] for d in dirs])
        Zd = np.array([d[1] for d in dirs])
        tags = [f"dir{i}" for i in range(len(dirs))]
        if extra is not None:
            Sd = np.vstack([Sd, extra[0]])
            Zd = np.vstack([Zd, extra[1]])
            tags += [f"pointwise-worst{i}" for i in range(len(extra[0]))]
        levels = (1.0, 4.0) if quick else (1.0, 1.5, 4.0, 25.0)
        S_rows: list[np.ndarray] = []
        Z_rows: list[np.ndarray] = []
        T: list[str] = []
        for lev in levels:
            t = scale_to_level(bounds.P, Sd, Zd, lev)
            S_rows.append(t[:, None] * Sd)
            Z_rows.append(t[:, None] * Zd)
            T += [f"{tg}@V0={lev:g}" for tg in tags]
        return np.vstack(S_rows), np.vstack(Z_rows), T
    L = bounds.L
    states = [(np.zeros(3), np.zeros(3)), (0.5 * e1, np.zeros(3)), (np.zeros(3), 2 * L * e2),
              (0.1 * dg, -2 * L * dg), (1e-3 * e1, L * e1)]
    if not quick:
        for _ in range(10):
            states.append((10 ** rng.uniform(-4, 0) * rng.normal(size=3), L * rng.normal(size=3)))
    return (np.array([s for s, _ in states]), np.array([z for _, z in states]),
            [f"state{i}" for i in range(len(states))])



def ultimate_states(bounds: CertifiedBounds, *, quick: bool = True,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """States inside {V <= 1, ||S|| <= S_ultimate}: S = 0 or ||S|| = S_ultimate, Z on V = 1
    (S = 0 only when ``bounds.S_ultimate_from_rest``: the energy cascade's invariant set).

    Parameters
    ----------
    bounds : CertifiedBounds
        With ``P`` and ``S_ultimate``.
    quick : bool
        4 Z directions, else 10.
    seed : int

    Returns
    -------
    S0, Z0 : ndarray, shape (m, 3)
    tags : list of str
    """
    assert bounds.P is not None and bounds.S_ultimate is not None
    rng = np.random.default_rng(seed + 11)
    e = np.eye(3)
    dg = np.ones(3) / math.sqrt(3.0)
    zdirs = [e[0], -e[0], e[1], dg]
    if not quick:
        zdirs += list(rng.normal(size=(6, 3)))
    S0, Z0, tags = [], [], []
    for i, zd in enumerate(zdirs):
        zd = np.asarray(zd) / np.linalg.norm(zd)
        starts = (np.zeros(3), bounds.S_ultimate * zd, -bounds.S_ultimate * zd,
                  bounds.S_ultimate * np.cross(zd, e[2] if abs(zd[2]) < 0.9 else e[0]))
        for j, sd in enumerate(starts[:1] if bounds.S_ultimate_from_rest else starts):
            if np.linalg.norm(sd) > 0:
                sd = sd / np.linalg.norm(sd) * bounds.S_ultimate
            # largest Z along zd with V(sd, t zd) <= 1 (V increases with t beyond the minimum)
            lo, hi = 0.0, 1.0
            while lyapunov_V(bounds.P, sd[None], (hi * zd)[None])[0] < 1.0:
                hi *= 2.0
            if lyapunov_V(bounds.P, sd[None], np.zeros((1, 3)))[0] > 1.0:
                continue
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if lyapunov_V(bounds.P, sd[None], (mid * zd)[None])[0] <= 1.0:
                    lo = mid
                else:
                    hi = mid
            S0.append(sd)
            Z0.append(lo * zd * (1 - 1e-9))
            tags.append(f"ult{i}.{j}")
    return np.array(S0), np.array(Z0), tags
