"""The ellipsoid family's structures beyond the compiled global forms (theory.md §II.8, §II.8b, §II.9).

Each ``try_*`` searches one structure, re-checks its float candidates exactly and returns
``(certificate, report, form)`` or None, updating the caller's solver tallies: the gsta form
(k2 > 0 = k4), its opt-in curve variant, and region links refining a certificate or starting from
the k4 = 0 energy argument.  ``ellipsoid.EllipsoidFamily.certify`` decides which run and in what order.
"""
from __future__ import annotations

import time

from gainsynth.families.ellipsoid_certificate import certificate_from_exact
from gainsynth.families.ellipsoid_conic import Form
from gainsynth.families.ellipsoid_search import search
from gainsynth.families.ellipsoid_verify import verify_exact_data

__all__ = ["GSTA_FORM", "try_gsta", "try_gsta_curve", "try_region"]

GSTA_FORM = Form("gsta")


def try_region(nz, best, statuses, tally, tried, bisect_steps):
    """The region form (theory.md §II.9): 3-state links on ||S|| <= sbar^2 chained from an outer
    argument, the k4 = 0 energy argument (``best`` None) or the certificate ``best`` (any form but
    region); kept only when tighter in ||Z|| than ``best``.  (cert, report, form) or None."""
    from gainsynth.families import ellipsoid_region as R
    if best is None:
        from gainsynth.families.ellipsoid_gsta import best_outer
        outer = {"kind": "energy", **best_outer(nz.kappa[1], nz.kappa[2])}
        z_beat = float("inf")
    else:
        if best[0].form not in ("3-state", "energy", "2-state", "gsta"):
            return None
        outer = {"kind": "certificate", "ex": best[0].exact}
        z_beat = best[0].Z_norm
    tried.append("region")
    ex = R.region_links(nz, outer, search, statuses, tally, bisect_steps, z_beat)
    if ex is None:
        return None
    rep = R.verify_region_data(ex)          # the whole chain: outer argument, links, containment
    tally["exact_checks"] += 1
    if not rep["passed"]:
        statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
        return None
    return certificate_from_exact(nz, ex), rep, R.REGION_FORM


def try_gsta(nz, statuses, tally, tried):
    """The generalized-STA form for k2 > 0, k4 = 0 (theory.md §II.8): (cert, report, form) or None."""
    from gainsynth.families import ellipsoid_gsta as G
    t0 = time.perf_counter()
    reg, cands = G.search_gsta(nz.kappa, statuses)
    tally["sec"] += time.perf_counter() - t0
    tally["n"] += sum(statuses.values())
    tried.append("gsta")
    for _level, alpha, P in cands:
        tally["exact_checks"] += 1
        ex = G.exact_gsta(nz.k, nz.L, reg, alpha, P)
        rep = verify_exact_data(ex)
        if rep["passed"]:
            return certificate_from_exact(nz, ex), rep, GSTA_FORM
        statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
    return None


def try_gsta_curve(nz, statuses, tally, tried):
    """The gsta curve variant (theory.md §II.8b, opt-in): the energy outer argument's region is too
    large for the vertex LMI; a second V proves the region and both are checked along all of s."""
    from gainsynth.families import ellipsoid_gsta2 as G2
    t0 = time.perf_counter()
    got = G2.search_curve(nz.kappa)
    tally["sec"] += time.perf_counter() - t0
    tried.append("gsta (curve)")
    if got is not None:
        tally["exact_checks"] += 1
        ex = G2.exact_curve_gsta(nz.k, nz.L, nz.kappa, got)
        rep = verify_exact_data(ex)
        if rep["passed"]:
            return certificate_from_exact(nz, ex), rep, GSTA_FORM
        statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
    return None
