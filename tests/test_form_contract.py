"""The contract every ellipsoid form meets, run on every registered form (and on a toy plug-in).

For each form, on the gain set it names as its example:
* it certifies, and the certificate file round-trips through ``verify_data`` with the same bounds;
* the evidence states the margin the form's check actually used;
* the bounds follow from the checked data (re-derived from the free variables, nothing else);
* V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) by central differences of V along (44), with the worst
  admissible xi, on levels of V where the form claims the decay (independent of the LMIs);
* tampering with a free variable never yields a tighter accepted claim, and some tampering is refused;
* a derived value stated differently in a file (older format) is refused, naming the field.
"""
from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from gainsynth.families.base import Verdict
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.ellipsoid.sdp import form_for
from gainsynth.families.ellipsoid.exact import from_jsonable, to_jsonable
from gainsynth.families.ellipsoid.form import EllipsoidForm
from gainsynth.families.schema import CertificateDataError
from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
from gainsynth.families.ellipsoid.forms.whole_space import WholeSpaceForm
from gainsynth.gains import DisturbanceBound, Gains
from level_sets import V_of, on_level, vdot_worst


class ToyForm(WholeSpaceForm):
    """A plug-in: the 3-state structure under another name (one class and one registry line)."""

    def pattern(self, kappa):
        return form_for("3-state", kappa[1] == 0, kappa[3] == 0)

    def applies(self, kappa):
        return kappa[1] > 0


TOY = ToyForm("toy-3-state", ((30, 1, 0.5, 0.001), 0.6062))


def _params():
    out = []
    for form in [*FORMS.values(), TOY]:
        marks = [pytest.mark.slow] if form.opt_in else []     # the curve variant takes 20-70 s
        out.append(pytest.param(form, marks=marks, id=form.name))
    return out


@pytest.fixture(scope="module")
def certified():
    """form name -> (form, gains, disturbance, result), certified with that form only."""
    cache: dict = {}

    def get(form: EllipsoidForm, monkeypatch):
        if form is TOY:
            monkeypatch.setitem(FORMS, TOY.name, TOY)          # the one registry line
        if form.name not in cache:
            k, L = form.example
            g, d = Gains(*k), DisturbanceBound(L=L, L_dot=None)
            cache[form.name] = (g, d, EllipsoidFamily().certify(g, d, {"forms": [form.name]}))
        return cache[form.name]
    return get


def _through_json(data):
    return json.loads(json.dumps(data, allow_nan=False))


@pytest.mark.parametrize("form", _params())
def test_certifies_round_trips_and_states_its_margin(form, certified, monkeypatch):
    g, d, r = certified(form, monkeypatch)
    assert r.certified, r.reason
    assert r.certificate.form == form.name and r.evidence["form"] == form.name
    fam = EllipsoidFamily()
    data = _through_json(fam.certificate_data(r, g, d))
    rc = fam.verify_data(data, g, d)
    assert rc.verdict is Verdict.CERTIFIED, rc.detail
    assert rc.bounds == {"S_norm": r.certificate.S_norm, "Z_norm": r.certificate.Z_norm}
    # the evidence's margin is the one this form's check used
    rep = recheck(form, r.certificate.exact)
    assert rep.passed and rep.exact_margin == form.exact_margin
    assert r.evidence["verification"]["exact_margin"] == str(form.exact_margin)
    assert r.evidence["verification"]["float_margin"] == form.float_margin


@pytest.mark.parametrize("form", _params())
def test_bounds_follow_from_the_free_variables_alone(form, certified, monkeypatch):
    g, d, r = certified(form, monkeypatch)
    c = r.certificate
    free = from_jsonable(_through_json(to_jsonable(form.free_variables(c.exact))))
    ex = form.rebuild(free, tuple(g.as_fractions()), c.exact["L"])
    assert form.verify(ex).passed
    b = form.bounds(ex)
    assert (b.S, b.Z, b.kind) == (c.S_norm, c.Z_norm, c.S_bound_kind)


@pytest.mark.parametrize("form", _params())
def test_decay_claim_by_finite_differences_along_the_loop(form, certified, monkeypatch):
    g, d, r = certified(form, monkeypatch)
    c = r.certificate
    rng = np.random.default_rng(3)
    worst, n = -math.inf, 0
    for _ in range(250):
        S0 = rng.normal(size=3) * math.sqrt(c.S_direct) * rng.uniform(0.01, 2.0)
        Z0 = rng.normal(size=3) * c.Z_norm
        for level in (1.0, 1.3, 3.0):
            S, Z = on_level(lambda S, Z: V_of(c.P, S, Z), S0, Z0, level)
            rr = np.linalg.norm(S)
            if rr == 0 or rr > c.decay_region_S:
                continue
            bound = -(c.alpha1 * rr ** -0.5 + c.alpha2) * (level - 1)
            vd = vdot_worst(c.P, g, d.L, S, Z)
            worst = max(worst, (vd - bound) / (1 + abs(vd) + abs(bound)))
            n += 1
    assert n > 200 and worst <= 1e-6, (n, worst)


def _leaves(obj, path=()):
    """Paths of the rational leaves ({"q": ...}) of JSON data."""
    if isinstance(obj, dict) and set(obj) == {"q"}:
        yield path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, path + (i,))


def _at(obj, path):
    for p in path[:-1]:
        obj = obj[p]
    return obj, path[-1]


@pytest.mark.parametrize("form", _params())
def test_tampering_never_gives_a_tighter_accepted_claim(form, certified, monkeypatch):
    from fractions import Fraction
    g, d, r = certified(form, monkeypatch)
    fam = EllipsoidFamily()
    data = _through_json(fam.certificate_data(r, g, d))
    leaves = list(_leaves(data["exact"]))
    assert leaves
    refused = 0
    for i, path in enumerate(leaves[:: max(1, len(leaves) // 40)]):
        for factor in (Fraction(-1), Fraction(1001, 1000), Fraction(1000)):
            b = copy.deepcopy(data)
            parent, key = _at(b["exact"], path)
            parent[key] = {"q": str(Fraction(parent[key]["q"]) * factor + (1 if factor == 1000 and i % 2 else 0))}
            # keep a matrix symmetric, so the edit reaches the check rather than the schema
            if len(path) >= 2 and isinstance(path[-1], int) and isinstance(path[-2], int):
                mat, (row, col) = _at(b["exact"], path[:-1])[0], path[-2:]
                mat[col][row] = copy.deepcopy(mat[row][col])
            b["claimed"] = {"S_norm": r.certificate.S_norm / 2, "Z_norm": r.certificate.Z_norm / 2}
            try:
                rc = fam.verify_data(b, g, d)
            except CertificateDataError:
                refused += 1
                continue
            # a tampered certificate may still be valid, but never for claims tighter than it gives
            if rc.verdict is Verdict.CERTIFIED:
                assert rc.bounds["S_norm"] <= b["claimed"]["S_norm"] and rc.bounds["Z_norm"] <= b["claimed"]["Z_norm"]
            else:
                refused += 1
    assert refused > 0


@pytest.mark.parametrize("form", _params())
def test_a_derived_value_in_a_file_is_re_derived_not_read(form, certified, monkeypatch):
    """Files written before the redesign also stored derived values: the complete data verifies, and
    each derived value stated differently is refused, naming the field."""
    g, d, r = certified(form, monkeypatch)
    fam = EllipsoidFamily()
    data = _through_json(fam.certificate_data(r, g, d))
    full = _through_json(to_jsonable({k: v for k, v in r.certificate.exact.items() if k != "outer"}
                                     | ({"outer": form.free_variables(r.certificate.exact)["outer"]}
                                        if "outer" in r.certificate.exact else {})))
    old = dict(data, exact=full)
    assert fam.verify_data(old, g, d).verdict is Verdict.CERTIFIED
    free = set(form.free_variables(r.certificate.exact))
    derived = [k for k in full if k not in free and k not in ("normalised",)]
    assert derived
    for key in derived:
        bad = copy.deepcopy(old)
        bad["exact"][key] = {"q": "12345"} if not isinstance(full[key], list) else [{"q": "7"}] * max(1, len(full[key]))
        with pytest.raises(CertificateDataError, match=key):
            fam.verify_data(bad, g, d)


@pytest.mark.parametrize("claimed, k", [("2-state", (30, 1, 0.5, 0.001)), ("energy", (30, 0, 0.5, 0))])
def test_a_form_named_for_gains_it_does_not_apply_to_is_malformed(claimed, k):
    """Found by the mutation benchmark: a 3-state or energy file relabelled 2-state (or energy for
    k4 = 0) reached the pattern table's ValueError, an internal error (exit 3)."""
    g, d = Gains(*k), DisturbanceBound(L=0.6062, L_dot=None)
    fam = EllipsoidFamily()
    data = _through_json(fam.certificate_data(fam.certify(g, d), g, d))
    data["form"] = claimed
    with pytest.raises(CertificateDataError, match="does not apply to these gains"):
        fam.verify_data(data, g, d)


@pytest.mark.parametrize("form", _params())
def test_a_missing_free_variable_is_malformed_not_an_internal_error(form, certified, monkeypatch):
    """Found by the mutation benchmark: the whole-space schema lists its free variables as optional
    (older files lay them out otherwise), and a dropped P or alpha2 reached a KeyError (exit 3)."""
    g, d, r = certified(form, monkeypatch)
    fam = EllipsoidFamily()
    data = _through_json(fam.certificate_data(r, g, d))
    places = [data["exact"]] + (data["exact"]["links"] if "links" in data["exact"] else [])
    for where in places:
        for key in list(where):
            bad = copy.deepcopy(data)
            target = bad["exact"] if where is data["exact"] else bad["exact"]["links"][places.index(where) - 1]
            del target[key]
            with pytest.raises(CertificateDataError, match="missing field"):
                fam.verify_data(bad, g, d)
