"""Search side of the ``ellipsoid`` family: float candidates from the compiled conic SDP.

Nothing returned here is a certificate: every candidate goes through ``exact``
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

from gainsynth.families.ellipsoid.sdp import ConicEllipsoidSDP, ZeroPattern, form_for
from gainsynth.families.ellipsoid.exact import S0
from gainsynth.floors import proven_floor_S

__all__ = ["ACCEPT_MARGIN", "forms_for", "r1_start", "sdp_for", "search"]

#: Smallest uniform SDP margin (normalised, scaled units) that is accepted as a candidate.
ACCEPT_MARGIN = 1e-9
#: Search: alpha1 = r kappa3 with r starting at r1_start(kappa3) (a law fitted to where the search
#: ended over the bench grid and the audit box: ~1 for kappa3 < 0.005, then ~0.073/sqrt(kappa3);
#: theory.md §II.3), multiplicative steps, at most ALPHA_MOVES moves.
R1_DEFAULT = 0.5
R1_LAW = 0.073
#: alpha1/kappa3 grid of the outer search when the start fails (the optimum was 0.01 for
#: k = (1.033, 3.211, 2.394, 0.001026), L = 1.936, where the former fallbacks 0.15, 0.05, 1.5 all failed).
R1_GRID = tuple(10 ** (-3.5 + 0.5 * j) for j in range(11))
ALPHA_STEP = 2.0
ALPHA_MOVES = 4
ALPHA_SHRINKS = 1
#: alpha2 = A2_RATIO kappa2 kappa3 in the 3-state form (the bound is insensitive to it).
A2_RATIO = 0.05
#: Target margin of the level search (>= ACCEPT_MARGIN) and its relative tolerance.
LAM_TARGET = 1.5e-9
LEVEL_RTOL = 1e-3
#: Root search: a Newton step (from below) is taken while its target is within NEWTON_REACH times
#: the current level, at most NEWTON_EXPANSIONS times before the one solve at the level cap.
NEWTON_REACH = 2.0
NEWTON_EXPANSIONS = 3
#: ... and the solve after a Newton step sits NUDGE * LEVEL_RTOL above the tangent's root: close to
#: the tolerance, so that a feasible point there has a margin well above LAM_TARGET (a candidate
#: barely above it tends to fail the exact re-check after rounding)
NUDGE = 0.9
#: Relative level above the best root of the robust last candidate.
POLISH = 0.01
#: Float candidates that get the exact re-check, best first, before giving up.
MAX_EXACT_TRIES = 3


_CACHE: dict = {}


def sdp_for(form: ZeroPattern, d2: Fraction, which: int = 2) -> ConicEllipsoidSDP:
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



def r1_start(kappa3: float) -> float:
    """The alpha1/kappa3 the search starts from: min(1, R1_LAW / sqrt(kappa3)), a function of the
    gains alone (a sweep's verdicts cannot depend on its order or chunking)."""
    return min(1.0, R1_LAW / math.sqrt(kappa3)) if kappa3 > 0 else R1_DEFAULT


def search(nz, form: ZeroPattern, sdp: ConicEllipsoidSDP, statuses: dict, iters: int, outer: bool = True) -> tuple:
    """Float candidates ``(level, a1, a2, vals)``, best (smallest level) first, and a function that
    solves one more, robust, candidate on demand (``None`` when nothing was found).

    Bisection (in sqrt(level)) on the level t of (P^-1)_33 for the concave increasing
    max-margin lam*(t), then a short multiplicative search on alpha1/kappa3 from a fixed start
    (deterministic: independent of earlier calls).

    Parameters
    ----------
    nz : Normalisation
        Exact units of the gain set.
    form : ZeroPattern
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
    a2 = A2_RATIO * k2 * k3 if form.alpha2 else 0.0
    # No warm start from earlier gain sets: a verdict and its bounds must not depend on
    # what else this process certified before (CI gates, sweeps in any order).
    r1 = r1_start(k3)
    found: dict = {}
    last_below: dict = {}   # r -> solution at the last infeasible level solved (for d lam/d r)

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
        """(margin, achieved level, d margin / d level) at level t, alpha1 = r kappa3."""
        st, vals, lm, _ = sdp.solve((k2, k3, k4, r * k3, a2), level=t)
        statuses[st] = statuses.get(st, 0) + 1
        if vals is None:
            return None, t, None
        if lm >= ACCEPT_MARGIN:
            found[(t, r)] = vals
        if lm < LAM_TARGET:
            last_below[r] = vals                          # the pattern search reads d lam/d alpha1 here
        return lm, min(t, achieved(vals)), vals.get("dlam_dt")

    def tangent(sample):
        """Where the tangent at an infeasible ``(t, lam, slope)`` meets LAM_TARGET: at or below
        the root, as lam*(t) is concave (None without a positive slope)."""
        if sample is None or not sample[2] or sample[2] <= 0:
            return None
        t, lm, d = sample
        return t + (LAM_TARGET - lm) / d

    def root(r, t_hi, lam_hi=None, t_lo=None):
        """Smallest level with margin >= LAM_TARGET at this alpha1, as (level, margin), or (None, None).

        lam*(t) is concave and nondecreasing (the level enters the Schur constraint linearly and
        only loosens it), nearly flat above the root and steep below it.  So: Newton steps from
        below on the solver's own sensitivity d lam*/dt (a supergradient: the tangent never
        overshoots the root), each followed by a solve just above the tangent's root;
        sqrt-bisection when there is no tangent.  When the root does not look near, one solve at
        ``t_cap`` decides: infeasible there means infeasible at every level up to it
        (monotonicity; the former doubling search gave up at the same level).  A feasible solve
        moves t_hi to the level it achieved.  t = 1 (||Z|| <= L) is never feasible (floor)."""
        t_lo = t_floor if t_lo is None else t_lo
        t_cap = t_hi * 2.0 ** 10
        below = None                       # (t, lam, slope) at the highest infeasible level solved
        if lam_hi is None:
            l_hi, a_hi, d = lam(t_hi, r)
        else:
            l_hi, a_hi, d = lam_hi, t_hi, None
        k = 0
        while l_hi is None or l_hi < LAM_TARGET:
            if t_hi >= t_cap or k >= 10:
                return None, None
            t_lo = t_hi
            if l_hi is None:               # the solver failed (not: infeasible): double, as it may
                t_hi = min(t_cap, 2.0 * t_hi)          # be degenerate only close to the root
            else:
                below = (t_hi, l_hi, d)
                est = tangent(below)
                near = est is not None and est <= NEWTON_REACH * t_hi and k < NEWTON_EXPANSIONS
                t_hi = (min(t_cap, max(est * (1 + NUDGE * LEVEL_RTOL), t_hi * (1 + LEVEL_RTOL)))
                        if near else t_cap)
            l_hi, a_hi, d = lam(t_hi, r)
            k += 1
        t_hi = max(a_hi, t_lo)
        for _ in range(iters + NEWTON_EXPANSIONS):
            est = tangent(below)
            if est is not None and est > t_lo:
                t_lo = min(est, t_hi)
            if t_hi - t_lo <= LEVEL_RTOL * t_hi:
                break
            if est is not None and t_lo * (1 + NUDGE * LEVEL_RTOL) < t_hi:
                t = t_lo * (1 + NUDGE * LEVEL_RTOL)
            else:
                t = (0.5 * (math.sqrt(t_lo) + math.sqrt(t_hi))) ** 2
            lt, at, d = lam(t, r)
            if lt is not None and lt >= LAM_TARGET:
                t_hi, l_hi = max(at, t_lo), lt
            else:
                t_lo = t
                if lt is not None:
                    below = (t, lt, d)
        return t_hi, l_hi

    t_best, l_best = root(r1, max(1.05 ** 2, 1.1 * t_floor))
    if t_best is None and outer:
        # outer search: the max margin at the largest level root() tries, on a fixed log grid of
        # alpha1/kappa3 (the optimum ranged from 0.01 to 1 over the audit box); best r first
        t_scan = 1.05 ** 2 * 2.0 ** 10
        scored = []
        for r_try in R1_GRID:
            lt, _, _ = lam(t_scan, r_try)
            if lt is not None and lt >= LAM_TARGET:
                scored.append((-lt, r_try))
        for _, r_try in sorted(scored)[:2]:
            r1 = r_try
            t_best, l_best = root(r1, max(1.05 ** 2, 1.1 * t_floor))
            if t_best is not None:
                break
    if t_best is None:
        return [], None
    # alpha1: multiplicative pattern search at a slightly tighter level; when neither direction
    # helps, the step is square-rooted (ALPHA_SHRINKS times): the optimum can sit on a narrow ridge
    # between factor-2 neighbours (k = (14, 1, 5, 0.001): feasible at r = 0.6, not at 0.457 or 0.914)
    step = ALPHA_STEP
    moved = False
    shrinks = 0
    for _ in range(ALPHA_MOVES + ALPHA_SHRINKS):
        t_try = t_best * (1 - 4 * LEVEL_RTOL)
        better = None
        g = sdp.dlam_dtheta(last_below[r1], 3) if r1 in last_below else None   # affine forms only
        if moved:
            dirs: tuple = (step,)
        elif g is not None and g != 0.0:
            # the margin's sensitivity just below this root points uphill: one neighbour, not two
            dirs = (max(step, 1 / step),) if g > 0 else (min(step, 1 / step),)
        else:
            dirs = (step, 1 / step)
        for f in dirs:
            lt, _, _ = lam(t_try, r1 * f)            # both directions compared on the first move
            if lt is not None and lt >= LAM_TARGET and (better is None or lt > better[1]):
                better = (r1 * f, lt, f)
        if better is None:
            if shrinks >= ALPHA_SHRINKS:
                break
            step, moved, shrinks = math.sqrt(max(step, 1 / step)), False, shrinks + 1
            continue
        r1, l_new, step = better[0], better[1], better[2]
        moved = True
        t_new, l_new = root(r1, t_try, l_new)
        if t_new is None:
            break
        t_best = t_new
    pts = sorted(((achieved(v), r * k3, a2, v) for (t, r), v in found.items()), key=lambda p: p[0])
    t_pol, r_pol = t_best * (1 + POLISH), r1

    def polish():
        """A last candidate with room to spare, solved only when the others fail the exact check:
        the max-margin point POLISH above the best level (the points at the root have margins
        just above LAM_TARGET, which rounding can eat at large d2)."""
        lam(t_pol, r_pol)
        v = found.get((t_pol, r_pol))
        return None if v is None else (achieved(v), r_pol * k3, a2, v)
    return pts[:MAX_EXACT_TRIES - 1], polish
