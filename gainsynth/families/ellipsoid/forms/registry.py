"""The ``ellipsoid`` family's forms, by name: the one place a stored form name is turned into code.

``FORMS`` maps each form's name to its object (:class:`~gainsynth.families.ellipsoid.form.EllipsoidForm`).
Adding a form is one class and one entry here; the contract test (``tests/test_form_contract.py``)
then runs on it.  :func:`recheck` is the family's one re-check: the search runs it on its own
candidates and ``gainsynth verify`` on a file's free variables, so one code path decides.
"""
from __future__ import annotations

from gainsynth.families.ellipsoid.form import CheckReport, EllipsoidForm
from gainsynth.families.ellipsoid.forms.gsta import GSTA
from gainsynth.families.ellipsoid.forms.gsta_curve import GSTA_CURVE
from gainsynth.families.ellipsoid.forms.region import RegionForm
from gainsynth.families.ellipsoid.forms.whole_space import ENERGY, THREE_STATE, TWO_STATE
from gainsynth.families.schema import CertificateDataError

__all__ = ["FORMS", "FORM_NAMES", "REGION", "form_named", "stored_form_name", "recheck"]


def form_named(name: str) -> EllipsoidForm | None:
    """The registered form called ``name``, or None."""
    return FORMS.get(name)


REGION = RegionForm(form_named)
#: Every form, by name, in the order the documentation lists them.
FORMS: dict[str, EllipsoidForm] = {f.name: f for f in (THREE_STATE, ENERGY, TWO_STATE, GSTA, GSTA_CURVE, REGION)}
FORM_NAMES = tuple(FORMS)


def stored_form_name(data: dict) -> object:
    """The form name a stored ellipsoid certificate states (files before the form redesign wrote the
    curve variant as ``form: "gsta"`` with ``variant: "curve"`` in its exact data)."""
    name = data.get("form")
    ex = data.get("exact")
    if name == "gsta" and isinstance(ex, dict) and ex.get("variant") == "curve":
        return GSTA_CURVE.name
    return name


def recheck(form: EllipsoidForm, ex: dict) -> CheckReport:
    """Re-check complete exact data the way a file is re-checked: rebuild it from the gains, L and
    the form's free variables alone, then verify the rebuilt data.  A candidate whose data a file
    could not carry (off its form's schema, e.g. a rational over the digit cap) fails: nobody could
    re-check it."""
    try:
        rebuilt = form.rebuild(form.free_variables(ex), tuple(ex["k"]), ex["L"])
    except CertificateDataError as exc:
        return CheckReport.refused(str(exc), form.exact_margin, form.float_margin)
    return form.verify(rebuilt)
