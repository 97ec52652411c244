"""Re-derive a stored ellipsoid certificate's verdict and bounds (``gainsynth verify``, sweep rows).

The inputs are the gains, L, the form's name and the form's free variables, nothing else:
:func:`recheck_data` looks the form up in the registry, lets it rebuild complete exact data from
the free variables (every derived quantity recomputed; a stored derived value that differs is
refused, naming the field), verifies that data, reads the bounds off it and compares the file's
claims with them exactly.
"""
from __future__ import annotations

import math
from fractions import Fraction

from gainsynth._strict import parse_number
from gainsynth.families.ellipsoid.exact import L_INFLATE, from_jsonable
from gainsynth.families.schema import CertificateDataError, Schema
from gainsynth.families.ellipsoid.forms.registry import FORM_NAMES, FORMS, stored_form_name
from gainsynth.gains import DisturbanceBound, Gains

__all__ = ["recheck_data"]

#: Keys of a stored ellipsoid certificate (``EllipsoidFamily.certificate_data``); ``floats`` is
#: for people and is never read.
DATA_KEYS = ("kind", "form", "exact", "claimed")
DATA_OPTIONAL = ("floats",)


def recheck_data(data: dict, gains: Gains, disturbance: DisturbanceBound) -> tuple[bool, str, dict]:
    """Re-derive a stored certificate's verdict (exact data and claimed bounds) without a solver.

    Parameters
    ----------
    data : dict
        What ``EllipsoidFamily.certificate_data`` stored (JSON-decoded).
    gains, disturbance
        What the certificate is about; L is inflated here exactly as the search inflated it.

    Returns
    -------
    (bool, str, dict)
        Whether every block re-checked and the claimed bounds follow from the checked data, what was
        checked, and the re-derived bounds (``S_norm``, ``Z_norm``; empty on failure).

    Raises
    ------
    CertificateDataError
        The data is not of its form's schema, names no registered form, or states a derived value
        that differs from the re-derived one (a malformed file: exit 2).
    """
    st = Schema(data, "ellipsoid", DATA_KEYS, DATA_OPTIONAL)
    name = stored_form_name(data)
    form = FORMS.get(name) if isinstance(name, str) else None
    if form is None:
        raise CertificateDataError(f"ellipsoid.form must be one of {', '.join(FORM_NAMES)}, got {str(name)[:40]!r}")
    k = tuple(gains.as_fractions())
    Lq = Fraction(disturbance.L) * L_INFLATE
    ex = form.rebuild(from_jsonable(st.raw("exact")), k, Lq)
    claim = Schema(st.raw("claimed"), "ellipsoid.claimed", ("S_norm", "Z_norm"), ("S_bound_kind",))
    # a claimed bound is a finite JSON number (never a bool, a string, NaN or infinity), compared exactly
    S_claim = Fraction(parse_number(claim.raw("S_norm"), field="ellipsoid.claimed.S_norm"))
    Z_claim = Fraction(parse_number(claim.raw("Z_norm"), field="ellipsoid.claimed.Z_norm"))
    try:
        rep = form.verify(ex)
    except (ArithmeticError, ValueError) as exc:       # e.g. outer constants of absurd multipliers
        return False, f"{form.name} form: the re-check could not be completed ({type(exc).__name__})", {}
    if not rep.passed:
        return False, f"{form.name} form: " + ("; ".join(rep.failures[:3]) or "exact re-check failed"), {}
    b = form.bounds(ex)
    if not (math.isfinite(b.S) and math.isfinite(b.Z)):
        return False, f"{form.name} form: the re-derived bounds are not finite", {}
    if S_claim < Fraction(b.S) or Z_claim < Fraction(b.Z):
        return False, (f"claimed bounds ||S|| <= {float(S_claim):.6g}, ||Z|| <= {float(Z_claim):.6g} are tighter "
                       f"than the checked certificate gives (||S|| <= {b.S:.6g}, ||Z|| <= {b.Z:.6g})"), {}
    if claim.has("S_bound_kind") and claim.raw("S_bound_kind") != b.kind:
        return False, (f"the file says the ||S|| bound is the {str(claim.raw('S_bound_kind'))[:40]!r} bound; the "
                       f"checked certificate's is the {b.kind!r} bound"), {}
    return True, (f"{form.name} form: every LMI block re-checked exactly (LDL^T) and in float; bounds "
                  f"re-derived from the checked data: ||S|| <= {b.S:.6g} ({b.kind}), ||Z|| <= {b.Z:.6g}"), \
        {"S_norm": b.S, "Z_norm": b.Z}
