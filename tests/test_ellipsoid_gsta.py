"""The gsta form (k2 > 0, k4 = 0; theory.md §II.8): certificates, exact re-check, and the two
claims it rests on checked independently by finite differences of V and E~ along (44)."""
import math
from fractions import Fraction

import numpy as np
import pytest

from gainsynth.closed_loop import rhs
from level_sets import on_level
from gainsynth.families.base import Verdict
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.ellipsoid.forms.gsta import outer_constants
from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
from gainsynth.gains import DisturbanceBound, Gains, PAPER_L

CASES = [((30, 1, 0.5, 0), PAPER_L), ((10, 2, 5, 0), 1.0)]


@pytest.fixture(scope="module", params=CASES, ids=["paper-k4=0", "10-2-5-0"])
def res(request):
    k, L = request.param
    # the gsta form itself (by default a loose gsta certificate is refined by the region form, §II.9)
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None), {"forms": ["gsta"]})
    return k, L, r


def test_k4_zero_is_certified_by_the_gsta_form(res):
    k, L, r = res
    assert r.certified, r.reason
    assert r.evidence["form"] == "gsta" and r.evidence["verification"]["exact"]
    c = r.certificate
    assert L <= c.Z_norm < 1.35 * L
    assert c.S_norm > 0


def test_certificate_data_round_trip_and_tampering(res):
    k, L, r = res
    fam, g, d = EllipsoidFamily(), Gains(*k), DisturbanceBound(L=L, L_dot=None)
    data = fam.certificate_data(r, g, d)
    assert fam.verify_data(data, g, d).verdict is Verdict.CERTIFIED
    import copy
    for path, value in ((("exact", "sbar"), {"q": "1/1000"}),          # region too small for the outer argument
                        (("exact", "outer", "mu"), {"q": "1000"}),        # premise mu <= kappa3/2 fails
                        (("exact", "alpha"), {"q": "1/3"})):              # alpha1, alpha2 no longer follow
        bad = copy.deepcopy(data)
        node = bad
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
        assert fam.verify_data(bad, g, d).verdict is Verdict.UNKNOWN
    bad = copy.deepcopy(data)
    bad["exact"]["P"][0][1] = {"q": str(Fraction(bad["exact"]["P"][0][1]["q"]) * 3)}
    bad["exact"]["P"][1][0] = bad["exact"]["P"][0][1]
    assert fam.verify_data(bad, g, d).verdict is Verdict.UNKNOWN
    # other gains, larger L: refused
    assert fam.verify_data(data, Gains(k[0], k[1] * 2, k[2], 0), d).verdict is Verdict.UNKNOWN
    assert fam.verify_data(data, g, DisturbanceBound(L=L * 1.01, L_dot=None)).verdict is Verdict.UNKNOWN


def _V(c, S, Z):
    k1, k2 = c.gains[0], c.gains[1]
    r = np.linalg.norm(S)
    phi = (r ** -0.5 + k2 / k1) * S if r > 0 else np.zeros(3)
    P2 = c.P2
    return P2[0, 0] * phi @ phi + 2 * P2[0, 1] * phi @ Z + P2[1, 1] * Z @ Z


def _vdot_worst(c, S, Z, h=1e-7):
    """V' by central differences along (44) with the worst admissible xi = L grad_S V/|grad_S V|."""
    g = Gains(*c.gains)
    gS = np.array([(_V(c, S + h * e, Z) - _V(c, S - h * e, Z)) / (2 * h) for e in np.eye(3)])
    xi = c.L * gS / np.linalg.norm(gS)
    dS, dZ = rhs(S, Z, xi, g)
    eps = 1e-7 * max(1.0, np.linalg.norm(S) ** 0.5)
    return (_V(c, S + eps * dS, Z + eps * dZ) - _V(c, S - eps * dS, Z - eps * dZ)) / (2 * eps)


def test_vdot_is_negative_on_the_level_set_for_the_worst_disturbance(res):
    k, L, r = res
    c = r.certificate
    rng = np.random.default_rng(5)
    region_S = r.evidence["gsta"]["region_S"]
    worst = -math.inf
    for _ in range(300):
        S0 = rng.normal(size=3) * (c.S_direct ** 0.5) * rng.uniform(0.05, 1.5)
        Z0 = rng.normal(size=3) * c.Z_norm
        for level in (1.0, 1.3):
            S, Z = on_level(lambda S, Z: _V(c, S, Z), S0, Z0, level)
            if np.linalg.norm(S) == 0 or np.linalg.norm(S) > region_S:
                continue
            rr = np.linalg.norm(S)
            bound = -(c.alpha1 * rr ** -0.5 + c.alpha2) * (level - 1)
            vd = _vdot_worst(c, S, Z)
            scale = 1 + abs(vd) + abs(bound)
            worst = max(worst, (vd - bound) / scale)
    assert worst <= 1e-6


def test_outer_argument_decay_by_finite_differences(res):
    """Normalised units: wherever E~ >= ebar, E~' <= -c for sampled states and disturbances."""
    k, L, r = res
    ex = r.certificate.exact
    kap = [float(v) for v in ex["kappa"]]
    k2, k3 = kap[1], kap[2]
    oc = outer_constants(Fraction(ex["kappa"][1]), Fraction(ex["kappa"][2]), Fraction(ex["outer"]["mu"]),
                         Fraction(ex["outer"]["sL"]))
    mu, mbar, Z0, c, ebar = (float(oc[n]) for n in ("mu", "m_bar", "Z0", "c", "ebar"))
    g = Gains(1.0, k2, k3, 0.0)

    def Et(S, Z):
        nz = np.linalg.norm(Z)
        chi = min(1.0, max(0.0, (nz - Z0) / Z0))
        m = S @ Z / nz if nz > 0 else 0.0
        return k3 * np.linalg.norm(S) + 0.5 * Z @ Z - mu * max(-mbar, min(mbar, m)) * chi
    rng = np.random.default_rng(9)
    n_checked = 0
    scales = (math.sqrt(ebar) * np.array([0.3, 1, 3, 10]))
    for _ in range(3000):
        sZ = rng.choice(scales)
        Z = rng.normal(size=3) * sZ
        S = rng.normal(size=3) * rng.choice([1e-3 * mbar, 0.3 * mbar, mbar, 10 * mbar, ebar / k3, 5 * ebar / k3])
        if rng.random() < 0.3:                     # S (nearly) along Z: the tube crossings
            S = Z / np.linalg.norm(Z) * rng.uniform(-2, 2) * mbar
        if Et(S, Z) < ebar:
            continue
        xi = rng.normal(size=3)
        xi = xi / np.linalg.norm(xi) * rng.uniform(0.5, 1.0)
        dS, dZ = rhs(S, Z, xi, g)
        h = 1e-7 * (1 + np.linalg.norm(S) ** 0.5)
        d = (Et(S + h * dS, Z + h * dZ) - Et(S - h * dS, Z - h * dZ)) / (2 * h)
        assert d <= -c * (1 - 1e-6) + 1e-9 * (1 + abs(d)), (S, Z, xi, d, -c)
        n_checked += 1
    assert n_checked > 500


def test_gsta_outer_premises_are_enforced():
    assert outer_constants(Fraction(1, 100), Fraction(1), Fraction(1), Fraction(1)) is None   # mu > k3/2
    assert outer_constants(Fraction(1, 100), Fraction(1), Fraction(1, 4), Fraction(1, 2)) is None  # tube
    rep = recheck(FORMS["gsta"], {"k": (1, 1, 1, Fraction(1, 10)), "L": 1, "P": [[1, 0], [0, 1]], "alpha": 1,
                            "sbar": 1, "outer": {"mu": Fraction(1, 4), "sL": 1}})
    assert not rep.passed                                                                       # k4 > 0


@pytest.mark.slow
def test_cross_check_cannot_beat_the_gsta_bounds():
    from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check
    r = EllipsoidFamily().certify(Gains(10, 2, 5, 0), DisturbanceBound(L=1.0, L_dot=None), {"forms": ["gsta"]})
    cc = cross_check(Gains(10, 2, 5, 0), CertifiedBounds(**r.certificate.bounds_for_crosscheck()), quick=True)
    assert not cc.violations
