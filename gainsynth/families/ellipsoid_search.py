"""Search side of the ``ellipsoid`` family: float candidates from the compiled conic SDP.

Nothing returned here is a certificate: every candidate goes through ``ellipsoid_exact``
(rounding, exact projection, float + exact re-check) before anything is reported.

* :func:`forms_for` picks the structures for a gain pattern (theory.md §II.2b);
* :func:`sdp_for` gives the compiled Clarabel data (once per process and key);
* :func:`search` bisects on the level of (P^-1)_33 for the max-margin problem and searches
  alpha1 from fixed starts (no state carried between calls: verdicts do not depend on order).
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from gainsynth.families.ellipsoid_conic import ConicEllipsoidSDP, Form, form_for
from gainsynth.families.ellipsoid_exact import S0
from gainsynth.floors import proven_floor_S

__all__ = ["ACCEPT_MARGIN", "forms_for", "sdp_for", "search"]

#: Smallest uniform SDP margin (normalised, scaled units) that is accepted as a candidate.
ACCEPT_MARGIN = 1e-9
#: Search: alpha1 = r kappa3 with r starting here (the optimum is ~0.7-1.0 over the grid we
#: measured, see theory.md §II.3), multiplicative steps, at most this many moves.
R1_DEFAULT = 0.5
#: alpha1/kappa3 grid of the outer search when the start fails (the optimum was 0.01 for
#: k = (1.033, 3.211, 2.394, 0.001026), L = 1.936, where the former fallbacks 0.15, 0.05, 1.5 all failed).
R1_GRID = tuple(10 ** (-3.5 + 0.5 * j) for j in range(11))
ALPHA_STEP = 2.0
ALPHA_MOVES = 4
#: alpha2 = A2_RATIO kappa2 kappa3 in the 3-state form (the bound is insensitive to it).
A2_RATIO = 0.05
#: Target margin of the level search (>= ACCEPT_MARGIN) and its relative tolerance.
LAM_TARGET = 1.5e-9
LEVEL_RTOL = 1e-3
#: Float candidates that get the exact re-check, best first, before giving up.
MAX_EXACT_TRIES = 3


_CACHE: dict = {}


def sdp_for(form: Form, d2: Fraction, which: int = 2) -> ConicEllipsoidSDP:
    """Compiled conic data (once per process and (form, d2, which))."""
    key = (form.key, d2, which)
    if key not in _CACHE:
        dz = (S0, S0 * S0 * d2, Fraction(1))
        _CACHE[key] = ConicEllipsoidSDP(dz, form, which)
    return _CACHE[key]


def forms_for(kappa) -> list:
    """Structures tried for these gains, best first (theory.md §II.2b).

    With k2, k4 > 0 the 3-state form comes first: its alpha2 > 0 gives Lemma 1's exponential
    estimate (gamma = beta = alpha2); the energy form (alpha2 = 0) is the fallback.
    """
    k2z, k4z = kappa[1] == 0, kappa[3] == 0
    if k2z and k4z:
        return [form_for("2-state", True, True)]
    if k4z:
        return [form_for("3-state", False, True)]
    if k2z:
        return [form_for("energy", True, False)]
    return [form_for("3-state", False, False), form_for("energy", False, False)]



def search(nz, form: Form, sdp: ConicEllipsoidSDP, statuses: dict, iters: int, outer: bool = True) -> list:
    """Float candidates ``(level, a1, a2, vals)``, best (smallest level) first.

    Bisection (in sqrt(level)) on the level t of (P^-1)_33 for the concave increasing
    max-margin lam*(t), then a short multiplicative search on alpha1/kappa3 from a fixed start
    (deterministic: independent of earlier calls).

    Parameters
    ----------
    nz : Normalisation
        Exact units of the gain set.
    form : Form
        Structure to solve for.
    sdp : ConicEllipsoidSDP
        Compiled data for ``form`` (``sdp_for``).
    statuses : dict
        Solver status tally, updated in place.
    iters : int
        Bisection steps per level search.
    outer : bool
        When the start alpha1/kappa3 = 0.5 fails, also score the fixed alpha1 grid (else give up).
    """
    kap = [float(x) for x in nz.kappa]
    k2, k3, k4 = kap[1], kap[2], kap[3]
    a2 = A2_RATIO * k2 * k3 if form.name == "3-state" else 0.0
    # No warm start from earlier gain sets: a verdict and its bounds must not depend on
    # what else this process certified before (CI gates, sweeps in any order).
    r1 = R1_DEFAULT
    found: dict = {}

    keep = [i for i in range(3) if i not in form.p_zero]
    iw = keep.index(sdp.which)          # the level bounds (P^-1) at this index
    # proven infeasible below: ||Z|| >= L (level 1), ||S|| >= the proven floor (normalised units,
    # level = ||S|| / (S0^2 sigma)); the bisection never goes below it
    if sdp.which == 2:
        t_floor = 1.0
    else:
        f = proven_floor_S(1.0, 1.0, k2, k3, k4)
        t_floor = (f if f is not None else 0.0) / float(S0 * S0) or 1e-6

    def achieved(vals):
        """(Pt^-1)_ww of the solution itself (<= the level asked for)."""
        Pk = vals["Pt"][np.ix_(keep, keep)]
        try:
            return float(np.linalg.inv(Pk)[iw, iw])
        except np.linalg.LinAlgError:
            return math.inf

    def lam(t, r):
        st, vals, lm, _ = sdp.solve((k2, k3, k4, r * k3, a2), level=t)
        statuses[st] = statuses.get(st, 0) + 1
        if vals is None:
            return None, t
        if lm >= ACCEPT_MARGIN:
            found[(t, r)] = vals
        return lm, min(t, achieved(vals))

    def root(r, t_hi, lam_hi=None, t_lo=None):
        """Bisection in sqrt(level); a feasible solve moves t_hi to the level it achieved.

        (lam*(t) is concave but nearly flat above the root and steep below it, so chords
        converge slowly; the achieved level of a max-margin solution is often far below
        the level asked for.)  t = 1 (||Z|| <= L) is never feasible (proved floor)."""
        t_lo = t_floor if t_lo is None else t_lo
        if lam_hi is None:
            l_hi, a_hi = lam(t_hi, r)
        else:
            l_hi, a_hi = lam_hi, t_hi
        k = 0
        while (l_hi is None or l_hi < LAM_TARGET) and k < 10:
            t_lo = t_hi
            t_hi *= 2.0
            l_hi, a_hi = lam(t_hi, r)
            k += 1
        if l_hi is None or l_hi < LAM_TARGET:
            return None, None
        t_hi = max(a_hi, t_lo)
        for _ in range(iters):
            if t_hi - t_lo <= LEVEL_RTOL * t_hi:
                break
            t = (0.5 * (math.sqrt(t_lo) + math.sqrt(t_hi))) ** 2
            lt, at = lam(t, r)
            if lt is not None and lt >= LAM_TARGET:
                t_hi, l_hi = max(at, t_lo), lt
            else:
                t_lo = t
        return t_hi, l_hi

    t_best, l_best = root(r1, max(1.05 ** 2, 1.1 * t_floor))
    if t_best is None and outer:
        # outer search: the max margin at the largest level root() tries, on a fixed log grid of
        # alpha1/kappa3 (the optimum ranged from 0.01 to 1 over the audit box); best r first
        t_scan = 1.05 ** 2 * 2.0 ** 10
        scored = []
        for r_try in R1_GRID:
            lt, _ = lam(t_scan, r_try)
            if lt is not None and lt >= LAM_TARGET:
                scored.append((-lt, r_try))
        for _, r_try in sorted(scored)[:2]:
            r1 = r_try
            t_best, l_best = root(r1, max(1.05 ** 2, 1.1 * t_floor))
            if t_best is not None:
                break
    if t_best is None:
        return []
    # alpha1: multiplicative pattern search at a slightly tighter level
    step = ALPHA_STEP
    moved = False
    for _ in range(ALPHA_MOVES):
        t_try = t_best * (1 - 4 * LEVEL_RTOL)
        better = None
        for f in ((step, 1 / step) if not moved else (step,)):
            lt, _ = lam(t_try, r1 * f)            # both directions compared on the first move
            if lt is not None and lt >= LAM_TARGET and (better is None or lt > better[1]):
                better = (r1 * f, lt, f)
        if better is None:
            break
        r1, l_new, step = better[0], better[1], better[2]
        moved = True
        t_new, l_new = root(r1, t_try, l_new)
        if t_new is None:
            break
        t_best = t_new
    pts = sorted(((achieved(v), r * k3, a2, v) for (t, r), v in found.items()), key=lambda p: p[0])
    return pts[:MAX_EXACT_TRIES]
