"""The ellipsoid family's optional hooks (:mod:`gainsynth.families.hooks`), on its MethodResult.

:class:`gainsynth.families.ellipsoid.EllipsoidFamily` delegates to these functions in one line
each: the proven floors next to its bounds, the cross-check of its ultimate bounds, and the
text of its verdict line.
"""
from __future__ import annotations

import textwrap
from typing import Any

from gainsynth._text import fmt
from gainsynth.families.base import MethodResult
from gainsynth.gains import DisturbanceBound, Gains

__all__ = ["floors", "cross_check", "summary", "details", "cross_check_text"]


def floors(result: MethodResult, gains: Gains, disturbance: DisturbanceBound) -> dict | None:
    """The proven floors (no certificate can go below) and the certified/floor ratios.

    A floor that comes out 0 says nothing and is reported as ``None`` ("no floor").
    Returns None unless ``result`` is certified with a ``bounds`` table.
    """
    from gainsynth.floors import proven_floor_S, proven_floor_Z
    b = result.evidence.get("bounds")
    if not result.certified or not isinstance(b, dict):
        return None
    fS = proven_floor_S(disturbance.L, *gains.as_tuple())
    fZ = proven_floor_Z(disturbance.L)
    out: dict[str, Any] = {"S_floor": fS if fS is not None and fS > 0 else None, "Z_floor": fZ}
    if out["S_floor"] is not None and b.get("S_norm") is not None:
        out["S_over_floor"] = b["S_norm"] / fS
    if b.get("Z_norm") is not None:
        out["Z_over_floor"] = b["Z_norm"] / fZ
    return out


def cross_check(result: MethodResult, gains: Gains, disturbance: DisturbanceBound, options: Any = None):
    """Attack the certified ultimate bounds, invariance and decay (quick mode); None if not certified."""
    if not result.certified or result.certificate is None:
        return None
    from gainsynth.simulation.crosscheck import CertifiedBounds
    from gainsynth.simulation.crosscheck import cross_check as attack
    return attack(gains, CertifiedBounds(**result.certificate.bounds_for_crosscheck()), quick=True)


def summary(result: MethodResult) -> str | None:
    """``||S|| <= ..., ||Z|| <= ..., alpha1 ..., alpha2 ...`` and the floors; None without bounds."""
    e = result.evidence
    if "bounds" not in e:
        return None
    b = e["bounds"]
    txt = (f"||S|| <= {fmt(b.get('S_norm'))} ({b.get('S_bound_kind')}), ||Z|| <= {fmt(b.get('Z_norm'))}, "
           f"alpha1 {fmt(e.get('alpha1'))}, alpha2 {fmt(e.get('alpha2'))}")
    if "S_over_floor" in b:
        txt += (f"; within {b['S_over_floor']:.3g}x / {b['Z_over_floor']:.3g}x of the proven floors "
                f"||S|| >= {fmt(b['S_floor'])}, ||Z|| >= {fmt(b['Z_floor'])}")
    return txt


def details(result: MethodResult) -> list[str]:
    """The entry into the certified level set from ``x0`` (or why no entry time is claimed)."""
    entry = result.evidence.get("entry")
    out = []
    if entry and "V0" in entry:
        out.append(f"    from x0: V0 = {entry['V0']:.4g}, V <= {entry['level']:g} after "
                   f"T_entry = {fmt(entry['T_entry'])} s")
    elif entry:                                   # gsta / region forms: no entry time is claimed
        for para in textwrap.wrap("from x0: " + str(entry.get("note", "")), 92):
            out.append(f"    {para}")
    return out


def cross_check_text(cc: dict) -> str:
    """The worst simulated norms and the certified/simulated ratios."""
    worst, ratio = cc.get("worst", {}), cc.get("ratio", {})
    return (f"worst ||S|| {fmt(worst.get('S_norm'))}, ||Z|| {fmt(worst.get('Z_norm'))}; certified/simulated "
            f"S {fmt(ratio.get('S_norm'))}, Z {fmt(ratio.get('Z_norm'))}")
