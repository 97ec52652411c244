"""Verification entry points of the ``ellipsoid`` family for every form.

:func:`verify_exact_data` dispatches a certificate's exact data to the check of its form (global
forms: ``ellipsoid_exact.verify_core_data``; gsta: ``ellipsoid_gsta.verify_gsta_data``; region:
``ellipsoid_region.verify_region_data``); :func:`recheck_data` re-derives a stored certificate
file's verdict and bounds (``gainsynth verify``).  Sits above the form modules, so none of them
imports it (the region form verifies its outer certificate with the form checks directly).
"""
from __future__ import annotations

from fractions import Fraction

from gainsynth.families.ellipsoid_exact import bounds_from_P, from_jsonable, verify_core_data
from gainsynth.gains import DisturbanceBound, Gains

__all__ = ["verify_exact_data", "recheck_data"]


def verify_exact_data(ex: dict) -> dict:
    """Float + exact re-check of a certificate's exact data, whatever its form.  A report dict with
    at least ``passed`` and ``failures``."""
    form = ex.get("form")
    if form == "gsta":
        from gainsynth.families.ellipsoid_gsta import verify_gsta_data
        return verify_gsta_data(ex)
    if form == "region":
        from gainsynth.families.ellipsoid_region import verify_region_data
        return verify_region_data(ex)
    return verify_core_data(ex)


def recheck_data(data: dict, gains: Gains, disturbance: DisturbanceBound) -> tuple[bool, str, dict]:
    """Re-derive a stored certificate's verdict (exact data and claimed bounds) without a solver.

    Returns
    -------
    (bool, str, dict)
        Whether every block re-checked and the claimed bounds follow from P, what was checked,
        and the bounds re-derived from the checked P (``S_norm``, ``Z_norm``; empty on failure).
    """
    try:
        ex = from_jsonable(data["exact"])
        claim = data["claimed"]
        S_claim, Z_claim = float(claim["S_norm"]), float(claim["Z_norm"])
        k = tuple(Fraction(v) for v in ex["k"])
        Lq = Fraction(ex["L"])
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
        return False, f"malformed ellipsoid data ({exc})", {}
    if k != tuple(gains.as_fractions()):
        return False, "the certificate's gains differ from the file's gains", {}
    if Lq < Fraction(disturbance.L):
        return False, f"the certificate covers ||xi|| <= {float(Lq):.6g} < the file's L = {disturbance.L:.6g}", {}
    try:
        rep = verify_exact_data(ex)
    except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError, AttributeError, OverflowError) as exc:
        return False, f"malformed ellipsoid data ({exc})", {}
    if not rep["passed"]:
        return False, "; ".join(rep["failures"][:3]) or "exact re-check failed", {}
    b = bounds_from_P(ex, k, Lq)
    tol = 1e-9
    if Z_claim < b["Z"] * (1 - tol) or S_claim < b["S"] * (1 - tol):
        return False, (f"claimed bounds ||S|| <= {S_claim:.6g}, ||Z|| <= {Z_claim:.6g} do not follow "
                       f"from P (re-derived {b['S']:.6g}, {b['Z']:.6g})"), {}
    return True, (f"every LMI block re-checked exactly (LDL^T) and in float; bounds re-derived from P: "
                  f"||S|| <= {b['S']:.6g} ({b['kind']}), ||Z|| <= {b['Z']:.6g}"), {"S_norm": b["S"], "Z_norm": b["Z"]}
