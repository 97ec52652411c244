"""The region form (theory.md §II.9): 3-state links certified on ||S|| <= sbar^2 only, chained from
an outer argument.  The claim V' <= -alpha1 ||S||^(-1/2) (V - 1) on the region is checked by central
differences of V along (44) with the worst admissible xi (independent of the LMI); the exact
re-check and the chain are attacked by tampering."""
import copy
import math
from fractions import Fraction

import numpy as np
import pytest

from level_sets import V_of, on_level, vdot_worst
from gainsynth.families.base import Verdict
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.schema import CertificateDataError
from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
from gainsynth.gains import DisturbanceBound, Gains

#: (gains, L, outer kind): k2 > 0 = k4 where the gsta form fails (energy outer argument), where it is
#: loose (its set is the outer argument), and a tiny-kappa4 energy certificate refined by two links.
CASES = [((2.294285515640151, 1.1695891652657415, 6.8628907355146245, 0.0), 1.0865210286376323, "energy"),
         ((10, 2, 5, 0), 1.0, "certificate"),
         ((1.2411, 3.754, 0.2084, 0.000125), 1.407, "certificate")]


@pytest.fixture(scope="module", params=CASES, ids=["k4=0-energy-outer", "k4=0-gsta-outer", "tiny-kappa4"])
def res(request):
    k, L, outer = request.param
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    return k, L, outer, r


def test_certified_by_the_region_form_and_tighter_than_what_it_refines(res):
    k, L, outer, r = res
    assert r.certified, r.reason
    assert r.evidence["form"] == "region" and r.evidence["verification"]["exact"]
    assert r.evidence["region"]["outer"] == outer
    c = r.certificate
    assert L <= c.Z_norm and c.S_norm > 0
    # the certificate the chain started from (other forms only) is looser
    others = ["gsta"] if k[3] == 0 else ["3-state", "energy"]
    r0 = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None), {"forms": others})
    if r0.certified:
        assert c.Z_norm < r0.certificate.Z_norm * 0.995
    else:
        assert outer == "energy"


def test_chain_and_lemma1_semantics(res):
    k, L, outer, r = res
    ex = r.certificate.exact
    rep = recheck(FORMS["region"], ex)
    assert rep.passed and len(ex["links"]) >= 1
    assert not r.certificate.lemma1()["available"]           # no envelope outside the region
    # each region contains the previous set's ||S|| bound (physical, exact)
    sh = Fraction(ex["L"]) / Fraction(ex["k"][0])
    regions = [(Fraction(lk["sbar"]) * sh) ** 2 for lk in ex["links"]]
    assert r.evidence["region"]["region_S"] == pytest.approx([float(x) for x in regions])


def test_vdot_claim_on_the_region_by_finite_differences(res):
    k, L, outer, r = res
    c = r.certificate
    g = Gains(*k)
    region = r.evidence["region"]["region_S"][-1]
    rng = np.random.default_rng(11)
    worst, n = -math.inf, 0
    for _ in range(400):
        S0 = rng.normal(size=3) * math.sqrt(c.S_direct) * rng.uniform(0.01, 2.0)
        Z0 = rng.normal(size=3) * c.Z_norm
        for level in (1.0, 1.2, 2.0):
            S, Z = on_level(lambda S, Z: V_of(c.P, S, Z), S0, Z0, level)
            rr = np.linalg.norm(S)
            if rr == 0 or rr > region:
                continue
            bound = -(c.alpha1 * rr ** -0.5 + c.alpha2) * (level - 1)
            vd = vdot_worst(c.P, g, L, S, Z)
            worst = max(worst, (vd - bound) / (1 + abs(vd) + abs(bound)))
            n += 1
    assert n > 300 and worst <= 1e-6


def test_round_trip_and_tampering(res):
    k, L, outer, r = res
    fam, g, d = EllipsoidFamily(), Gains(*k), DisturbanceBound(L=L, L_dot=None)
    data = fam.certificate_data(r, g, d)
    assert fam.verify_data(data, g, d).verdict is Verdict.CERTIFIED

    def bad(edit):
        b = copy.deepcopy(data)
        edit(b["exact"])
        return fam.verify_data(b, g, d).verdict

    def shrink_region(ex):        # the region no longer holds the previous set's bound (nor V <= 1)
        ex["links"][0]["sbar"] = {"q": str(Fraction(ex["links"][0]["sbar"]["q"]) / 4)}

    def scale_P(ex):
        lk = ex["links"][-1]
        lk["P"][0][2] = lk["P"][2][0] = {"q": str(Fraction(lk["P"][0][2]["q"]) * 3)}

    def no_links(ex):
        ex["links"] = []

    def swap_outer(ex):           # an energy outer argument needs k4 = 0; a certificate outer, its gains
        if ex["outer"]["kind"] == "energy":
            ex["outer"]["mu"] = {"q": "1000"}
        else:
            ex["outer"]["ex"]["P"][0][0] = {"q": "-1"}        # the outer certificate fails its re-check

    def drop_multiplier(ex):
        lk = ex["links"][-1]
        lk["tau"][0] = {"q": "-1"}
    def garbage_outer(ex):        # malformed data: refused naming the field (exit 2), never an internal error
        if ex["outer"]["kind"] == "energy":
            ex["outer"]["sL"] = "x"
        else:
            ex["outer"]["ex"] = "nonsense"

    def garbage_link(ex):
        ex["links"][-1]["P"] = [[1]]
    for edit in (shrink_region, scale_P, swap_outer, drop_multiplier):
        assert bad(edit) is Verdict.UNKNOWN, edit.__name__
    for edit, field in ((no_links, "links"), (garbage_outer, "outer"), (garbage_link, "P")):
        with pytest.raises(CertificateDataError, match=field):
            bad(edit)
    # claimed bounds tighter than P gives: refused
    b = copy.deepcopy(data)
    b["claimed"]["Z_norm"] *= 0.9
    assert fam.verify_data(b, g, d).verdict is Verdict.UNKNOWN
    assert fam.verify_data(data, g, DisturbanceBound(L=L * 1.01, L_dot=None)).verdict is Verdict.UNKNOWN


def test_energy_outer_argument_is_refused_for_k4_positive():
    k, L = (1.2411, 3.754, 0.2084, 0.000125), 1.407
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    ex = copy.deepcopy(r.certificate.exact)
    ex["outer"] = {"kind": "energy", "mu": Fraction(1, 100), "sL": Fraction(1)}
    rep = recheck(FORMS["region"], ex)
    assert not rep.passed and "energy outer argument" in rep.failures[0]


def test_cross_check_cannot_beat_a_region_certificate():
    from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check
    k, L = CASES[0][0], CASES[0][1]
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    cc = cross_check(Gains(*k), CertifiedBounds(**r.certificate.bounds_for_crosscheck()), quick=True)
    assert not cc.violations
    assert cc.worst["Z_norm"] <= r.certificate.Z_norm


def test_the_claim_test_has_teeth_outside_the_region():
    """For (10, 2, 5, 0) the region matters: beyond it the same sampled test finds V' above the claim
    (so the test above would catch a region reported larger than the one certified)."""
    k, L = (10, 2, 5, 0), 1.0
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    c, g = r.certificate, Gains(*k)
    region = r.evidence["region"]["region_S"][-1]
    rng = np.random.default_rng(1)
    worst = -math.inf
    for _ in range(300):
        S0 = rng.normal(size=3) * math.sqrt(region) * rng.uniform(0.01, 30)
        Z0 = rng.normal(size=3) * c.Z_norm * rng.uniform(0.1, 10)
        for level in (3.0, 30.0, 300.0, 3000.0):
            S, Z = on_level(lambda S, Z: V_of(c.P, S, Z), S0, Z0, level)
            rr = np.linalg.norm(S)
            if rr <= region:
                continue
            vd, bound = vdot_worst(c.P, g, L, S, Z), -(c.alpha1 * rr ** -0.5) * (level - 1)
            worst = max(worst, (vd - bound) / (1 + abs(vd) + abs(bound)))
    assert worst > 1e-3
