"""The region form of the ``ellipsoid`` family: a 3-state V certified on {||S|| <= sbar^2} only.

theory.md §II.9.  With x = (1, s, s^2, a, b, s b) the certificate's function is
F = r^(-1/2) x'(Qw + N1)x + x'(Qu + N2)x (+ the perpendicular part).  For 0 < s <= sbar,

    x'(Qw + N1)x + s x'(Qu + N2)x = (1 - s/sbar) x'(Qw + N1)x + (s/sbar) x'(Qw + N1 + sbar (Qu + N2))x,

so Qw + N1 <= 0 and Qw + N1 + sbar (Qu + N2) <= 0 (likewise Pi_w, Pi_w + sbar Pi_u) give F <= 0,
i.e. V' <= -(alpha1 r^(-1/2) + alpha2)(V - 1), on the region.  No unweighted entry has to be <= 0
on its own any more, which is what made the global 3-state form impossible for k2 > 0 = k4
(§II.2b) and loose for tiny kappa4.  With {V <= 1} inside the region ((P^-1)_11 < sbar^2) the set is
invariant; it attracts once every trajectory ends up in the region for good, which an *outer*
argument proves: the k4 = 0 energy argument of §II.8 (r <= r_K ultimately) or an already verified
certificate whose ||S|| bound (over its set, or ultimate) lies inside the region.  Links chain:
each link's set is the next one's outer argument, and a smaller region gives a tighter V.

Nothing here certifies anything on its own: :func:`verify_region_data` re-checks every link and the
chain exactly (``ellipsoid_exact`` conventions: float eigenvalues plus LDL^T over Q).
"""
from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np

from gainsynth import verify as V
from gainsynth._rational import fast_rationals
from gainsynth.conic import SvecRows, clarabel_solve, stack_fixed
from gainsynth.families.ellipsoid_conic import BLOCKS, Form, finish_solve, form_for
from gainsynth.families.ellipsoid_core import X_EXPS_ELLIPSOID, multiplier_residual
from gainsynth.families.ellipsoid_bounds import _inv3, bounds_from_P
from gainsynth.families.ellipsoid_exact import (EXACT_MARGIN, FLOAT_REL_MARGIN, S0, exact_data,
                                               rebuild_check_blocks)

__all__ = ["REGION_FORM", "RegionSDP", "region_links", "verify_region_data", "set_r_bound"]

REGION_FORM = Form("region")
#: The region's radius sits this much above the outer bound (relative, in s = ||S||^(1/2)).
SBAR_SLACK = Fraction(1, 10**6)
#: (P^-1)_11 <= (1 - CAP_SLACK) sbar^2 in the SDP, so the exact strict inequality survives rounding.
CAP_SLACK = 1e-6
#: At most this many links, and a link is kept only when it is this much tighter in ||Z||.
MAX_LINKS = 4
LINK_GAIN = 0.005
#: Region radii tried per link: sbar = s_min (3/2)^j, J_START <= j < SBAR_PROBES (up to ~38 x s_min),
#: the smallest that works, then j < J_START (J_START = 0 for a first link from the energy argument).
SBAR_PROBES = 10
J_START = 1
#: A further link is tried only when the last one's ||S|| bound put the region this much lower (in s):
#: measured on the bench grid, a second link from a region within 3 % of the first only repeated it.
LINK_SHRINK = 0.9
#: Region blocks: (name, weighted block, unweighted block) combined as W + sbar U.
REGION_BLOCKS = (("weighted", "weighted", None), ("region", "weighted", "unweighted"),
                 ("perp_weighted", "perp_weighted", None), ("perp_region", "perp_weighted", "perp_unweighted"))


class RegionSDP:
    """The max-margin SDP of one region link, on the compiled data of the 3-state form.

    Same variable vector and objective modes as :class:`ConicEllipsoidSDP` (whose block
    coefficients it combines per solve); the unweighted blocks enter only through W + sbar U, and a
    second Schur block keeps {V <= 1} inside the region: (P^-1)_11 <= (1 - CAP_SLACK) sbar^2."""

    def __init__(self, base, sbar: float):
        if base.form.name != "3-state":
            raise ValueError("the region form is built on the 3-state form's data")
        self.base = base
        self.sbar = float(sbar)
        self.which = base.which
        self.form = REGION_FORM
        self.n_solves = 0
        self.solver_seconds = 0.0
        self._svec = {n: SvecRows(tuple(range(base.C0[w].shape[0]))) for n, w, _ in REGION_BLOCKS}
        # (Pt^-1)_11 <= (1 - CAP_SLACK) sbar^2 / dz0^2 (scaled units): {V <= 1} inside the region
        self._cap_rows = base.schur_rows(0, level_var=False,
                                         level=(1 - CAP_SLACK) * self.sbar ** 2 / base.dz[0] ** 2)

    def assemble(self, theta, level: float) -> tuple:
        """Clarabel data (q, A, b, cones, column of the level) of ``max lam`` at level t."""
        import clarabel
        b = self.base
        coeffs = {n: b._block_coeffs(n, theta) for n in BLOCKS}
        A_rows, b_rows, cones = [b.A_lin], [b.b_lin], [clarabel.NonnegativeConeT(b.A_lin.shape[0])]
        for name, w, u in REGION_BLOCKS:
            C, G = coeffs[w]
            if u is not None:
                Cu, Gu = coeffs[u]
                C, G = C + self.sbar * Cu, G + self.sbar * Gu
            sv = self._svec[name]
            Ab, bb = sv.neg_block(C, G)
            Ab[sv.diag, b.i_lam] += 1.0
            A_rows.append(Ab)
            b_rows.append(bb)
            cones.append(clarabel.PSDTriangleConeT(sv.m))
        for Ak, bk, mk in b.fixed_psd_blocks() + [self._cap_rows]:
            A_rows.append(Ak)
            b_rows.append(bk)
            cones.append(clarabel.PSDTriangleConeT(mk))
        q, fixed, val = b._objective(None, level)
        A, rhs, col = stack_fixed(A_rows, b_rows, fixed, val)
        return q, A, rhs, cones, fixed, val, col

    def solve(self, theta, *, level=None, lam_fixed=None, options=None):
        """``(status, values or None, lam, t)`` as :meth:`ConicEllipsoidSDP.solve` (max-margin mode)."""
        if lam_fixed is not None:
            raise ValueError("the region SDP has the max-margin mode only")
        q, A, rhs, cones, fixed, val, col = self.assemble(np.asarray(theta, float), level)
        sol, status, dt = clarabel_solve(q, A, rhs, cones, options)
        status, vals = finish_solve(self, self.base, sol, status, dt, fixed, val)
        if vals is None:
            return status, None, None, None
        vals["dlam_dt"] = -float(np.dot(np.asarray(sol.z), col))
        return status, vals, vals["lam"], vals["t"]

    @staticmethod
    def dlam_dtheta(vals, m):
        """No alpha sensitivity on this path (the search then compares both neighbours)."""
        return None


# ----------------------------------------------------------------------------- exact helpers
def set_r_bound(ex: dict, k, Lq: Fraction) -> Fraction | None:
    """A bound on ||S|| that every trajectory ends up below for good, from a *verified* certificate
    or link ``ex``: the smallest of its bounds (``bounds_from_P``: direct over {V <= 1}, or ultimate:
    cascade, section, energy cascade; each holds on an invariant set every trajectory approaches,
    theory.md §II.4), as the exact value of that outward-rounded float (None if it is not finite)."""
    return _r_of(bounds_from_P(ex, k, Lq))


def _r_of(bounds: dict) -> Fraction | None:
    """The exact value of a ``bounds_from_P`` result's ||S|| bound (None if it is not finite)."""
    S = bounds["S"]
    return Fraction(S) if math.isfinite(S) else None


def _sbar_above(r_bound: Fraction, sh: Fraction) -> Fraction:
    """A rational normalised sbar just above the bound: (sbar sh)^2 > r_bound (physical ||S||)."""
    s = Fraction(math.sqrt(float(r_bound)) / float(sh) * (1 + 1e-6)).limit_denominator(10**6)
    while (s * sh) ** 2 <= r_bound:
        s *= 1 + SBAR_SLACK
    return s


# ----------------------------------------------------------------------------- search
def region_links(nz, outer: dict, search_fn, statuses: dict, tally: dict, bisect_steps: int,
                 z_to_beat: float = math.inf) -> dict | None:
    """Build the chain of region links from ``outer``; the exact data of the tightest chain, or None.

    ``outer``: ``{"kind": "energy", "mu", "sL", "r_K"}`` (normalised, k4 = 0) or
    ``{"kind": "certificate", "ex": <verified exact data>}``.  ``search_fn`` is
    ``ellipsoid_search.search`` (passed in: this module does not import the search).
    Links are added while each tightens ||Z|| by LINK_GAIN over the one before; the chain is
    returned only if its last link beats ``z_to_beat`` (physical ||Z||) by LINK_GAIN.  Every link
    passed its own exact check; the caller re-checks the whole chain (:func:`verify_region_data`)
    before anything is reported."""
    sh = nz.sh
    r_prev = (outer["r_K"] * sh * sh if outer["kind"] == "energy"
              else set_r_bound(outer["ex"], nz.k, nz.L))
    if r_prev is None:
        return None
    base_form = form_for("3-state", False, nz.kappa[3] == 0)
    links: list = []
    best_z = math.inf          # a first link looser than the outer set still shrinks the region
    for _ in range(MAX_LINKS):
        # from the energy argument's r_K (far above the attractor) the smallest region comes first
        j_start = 0 if (outer["kind"] == "energy" and not links) else J_START
        link = _link(nz, _sbar_above(r_prev, sh), base_form, search_fn, statuses, tally, bisect_steps, j_start)
        if link is None:
            break
        b = bounds_from_P(link, nz.k, nz.L)
        z = b["Z"]
        if z >= best_z * (1 - LINK_GAIN):
            break
        links.append(link)
        best_z = z
        r_next = _r_of(b)
        if r_next is None or r_next > r_prev * LINK_SHRINK ** 2:
            break
        r_prev = r_next
    if not links or best_z >= z_to_beat * (1 - LINK_GAIN):
        return None
    out_data = ({"kind": "energy", "mu": outer["mu"], "sL": outer["sL"]} if outer["kind"] == "energy"
                else {"kind": "certificate", "ex": outer["ex"]})
    return {"form": "region", "k": nz.k, "L": nz.L, "outer": out_data, "links": links}


def _link(nz, s_min: Fraction, base_form, search_fn, statuses, tally, bisect_steps,
          j_start: int) -> dict | None:
    """One link on the smallest region that works: sbar = s_min (3/2)^j for j = j_start, j_start + 1,
    ... (a smaller region relaxes the LMI W + sbar U but caps the ellipsoid's reach in s; measured,
    the bound is mostly best just above the feasible threshold) whose float candidates pass the
    exact check, then j < j_start.  The exact link data, or None."""
    def solve_at(j):
        sbar = Fraction(float(s_min) * 1.5 ** j).limit_denominator(10**6)   # small exact numbers
        while sbar < s_min:
            sbar *= 1 + SBAR_SLACK
        su, d2 = _units_for(nz, float(sbar))
        nzd = dataclasses.replace(nz, d2=d2, s_unit=su)
        sdp = RegionSDP(_base_sdp(su, d2, base_form), float(sbar))
        pts, polish = search_fn(nzd, REGION_FORM, sdp, statuses, bisect_steps, outer=True)
        tally["n"] += sdp.n_solves
        tally["sec"] += sdp.solver_seconds
        return (sbar, nzd, pts, polish) if pts else None

    # the first j from j_start up whose float candidates pass the exact check (on the bench grid the
    # threshold sat at j = 2; j = 0 and 1 cost an infeasible search of 13 solves each, and where
    # j = 1 and j = 2 both worked the bounds agreed to 1e-5); the float check's relative margin can
    # fail at large sbar (block norms ~1e4), so the smaller radii are the last resort
    for j in list(range(j_start, SBAR_PROBES)) + list(range(j_start)):
        got = solve_at(j)
        if got is None:
            continue
        sbar, nzd, pts, polish = got
        cands = list(pts) + ([None] if polish is not None else [])
        for p in cands:
            if p is None:
                p = polish()
                if p is None:
                    break
            _level, a1, a2, vals = p
            tally["exact_checks"] += 1
            ex = exact_data(nzd, base_form, vals, a1, a2)
            if ex is None:
                continue
            ex["sbar"] = sbar
            if _check_link(fast_rationals(ex))["passed"]:
                return ex
            statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
    return None


#: Scales of s inside the link SDPs: powers of two (compiled models are cached per scale).
S_UNITS = tuple(Fraction(2) ** j for j in range(1, 9))
_BASES: dict = {}


def _units_for(nz, sbar: float) -> tuple:
    """(s unit, d2) of a link: s is scaled by the power of two nearest sbar (s reaches sbar on the
    region), s^2 by that squared times d2 >= 1, where d2 keeps at least the gains' own s^2 scale."""
    from gainsynth.families.ellipsoid_exact import D2_LATTICE
    su = min(S_UNITS, key=lambda u: abs(math.log(float(u) / max(sbar, 1e-300))))
    want = max(1.0, float(S0 * S0 * nz.d2) / float(su * su))
    return su, min(D2_LATTICE, key=lambda d: abs(math.log(float(d) / want)))


def _base_sdp(su: Fraction, d2: Fraction, form):
    """The compiled 3-state conic data at the s unit ``su`` (once per process and key)."""
    from gainsynth.families.ellipsoid_conic import ConicEllipsoidSDP
    key = (su, d2)
    if key not in _BASES:
        _BASES[key] = ConicEllipsoidSDP((su, su * su * d2, Fraction(1)), form)
    return _BASES[key]


# ----------------------------------------------------------------------------- exact re-check
def _check_link(exq: dict) -> dict:
    """Float + exact check of one link's blocks (W, W + c U for both parts, P > 0, tau >= 0), the
    multiplier identity and (P^-1)_11 < (sbar sh)^2.  ``exq``: the link's data on GMP rationals."""
    k, Lq = exq["k"], exq["L"]
    sh = Lq / k[0]
    sbar = exq["sbar"]
    fails = []
    if not sbar > 0:
        return {"passed": False, "failures": ["sbar > 0 required"]}
    bq, bf, tau_q = rebuild_check_blocks(exq)
    c_q = sbar * sh * exq["fu"] / exq["fw"]          # sbar (physical) in the scaled blocks' units

    def combined(bl, c):
        out = {"P": bl["P"]}
        for name, w, u in REGION_BLOCKS:
            M = bl[w][0] if u is None else bl[w][0] + bl[u][0] * c
            out[name] = (M, "<=0")
        return out
    fc = V.float_check(combined(bf, float(c_q)), FLOAT_REL_MARGIN)
    xc = V.exact_check(combined(bq, c_q), EXACT_MARGIN)
    tc = V.exact_check({"tau": tau_q}, Fraction(0))
    fails += fc.failures() + xc.failures + tc.failures
    ident = all(v == 0 for v in multiplier_residual(exq["N1"], exq["N2"], X_EXPS_ELLIPSOID).values())
    if not ident:
        fails.append("multiplier identity r^-1/2 x'N1x + x'N2x == 0 does not hold exactly")
    a_ok = exq["alpha1"] > 0 and exq["alpha2"] >= 0
    if not a_ok:
        fails.append("alpha1 > 0 and alpha2 >= 0 required")
    # (P^-1)_11 once P > 0 is proved exactly (it is one of the exact blocks)
    r_in = _inv3(exq["P"])[0][0] if xc.passed else None
    inside = r_in is not None and r_in < (sbar * sh) ** 2
    if xc.passed and not inside:
        fails.append("{V <= 1} is not inside the region ((P^-1)_11 >= sbar^2)")
    passed = fc.passed and xc.passed and tc.passed and ident and a_ok and inside
    return {"passed": passed, "failures": fails, "float": fc, "exact": xc,
            "min_float_slack": min(-b.extreme_eig if b.sense == "<=0" else b.extreme_eig for b in fc.blocks)}


def verify_region_data(ex: dict) -> dict:
    """Exact re-check of a region chain: the outer argument, every link, and that each link's region
    holds the previous set ((previous bound on ||S||) < sbar^2, physical).  Returns a report dict."""
    from gainsynth.families.ellipsoid_exact import verify_core_data
    from gainsynth.families.ellipsoid_gsta import normalised_kappa, outer_constants, verify_gsta_data
    links = ex.get("links") or []
    if not links:
        return {"passed": False, "failures": ["a region certificate needs at least one link"]}
    k = tuple(Fraction(v) for v in ex["k"])
    Lq = Fraction(ex["L"])
    sh = Lq / k[0]
    fails: list = []
    outer = ex["outer"]
    r_prev = None                  # the previous set's bound on ||S|| (physical, exact)
    if outer.get("kind") == "energy":
        kap = normalised_kappa(k, Lq)
        oc = outer_constants(kap[1], kap[2], Fraction(outer["mu"]), Fraction(outer["sL"]))
        if kap[3] != 0 or oc is None:
            fails.append("the energy outer argument needs k2 > 0 = k4 and its premises")
        else:
            r_prev = oc["r_K"] * sh * sh
    elif outer.get("kind") == "certificate":
        oex = outer["ex"]
        if tuple(Fraction(v) for v in oex["k"]) != k or Fraction(oex["L"]) != Lq:
            fails.append("the outer certificate is for other gains or another L")
        else:
            orep: dict = (verify_gsta_data(oex) if oex.get("form") == "gsta" else verify_core_data(oex))
            if orep["passed"]:
                r_prev = set_r_bound(oex, k, Lq)
            else:
                fails.append("the outer certificate fails its re-check: "
                             + "; ".join(str(f) for f in orep["failures"][:2]))
    else:
        fails.append(f"unknown outer argument {outer.get('kind')!r}")
    reports = []
    for i, link in enumerate(links):
        if tuple(Fraction(v) for v in link["k"]) != k or Fraction(link["L"]) != Lq:
            fails.append(f"link {i} is for other gains or another L")
            break
        rep = _check_link(fast_rationals(link))
        reports.append(rep)
        if not rep["passed"]:
            fails += [f"link {i}: {f}" for f in rep["failures"][:3]]
            break
        sbar = Fraction(link["sbar"])
        if r_prev is None or not r_prev < (sbar * sh) ** 2:
            fails.append(f"link {i}: the previous set's ||S|| bound is not inside its region (the outer "
                         "argument does not bring every trajectory into it for good)")
            break
        r_prev = set_r_bound(link, k, Lq)
    passed = not fails and len(reports) == len(links)
    last = reports[-1] if reports else None
    return {"passed": passed, "failures": fails, "float": last["float"] if last else None,
            "exact": last["exact"] if last else None, "identity": passed, "links": len(links),
            "zero_rows": {}, "zero_rows_exact": True, "float_margin": FLOAT_REL_MARGIN,
            "exact_margin": EXACT_MARGIN,
            "min_float_slack": min(r["min_float_slack"] for r in reports) if reports else -math.inf}
