"""The energy cascade on ||S|| (theory.md §II.4), checked against independent computations."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gainsynth.closed_loop import rhs
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.ellipsoid.energy_cascade import energy_cascade
from gainsynth.families.ellipsoid.forms.registry import FORMS
from gainsynth.families.ellipsoid.recheck import recheck_data
from gainsynth.gains import DisturbanceBound, Gains
from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check

PAPER_L = 0.35 * math.sqrt(3)
#: (gains, L): the paper's case, an energy form with tiny kappa4 and a gsta form (k4 = 0)
CASES = [((30.0, 1.0, 0.5, 0.001), PAPER_L), ((1.199, 8.565, 6.718, 0.0001519), 0.385),
         ((5.626, 5.431, 8.861, 0.0), 0.439)]


def _energy(S, Z, k):
    r = float(np.linalg.norm(S))
    return 0.5 * float(Z @ Z) + k[2] * r + 0.5 * k[3] * r * r


def test_energy_identity_matches_finite_differences():
    """E' = (k3 + k4 r)(-k1 s - k2 r + u'xi) along closed_loop.rhs (3-D states, any xi)."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        k = tuple(float(x) for x in rng.uniform(0.1, 5, 4))
        g = Gains(*k)
        S, Z, xi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        dS, dZ = rhs(S, Z, xi, g)
        h = 1e-6
        fd = (_energy(S + h * dS, Z + h * dZ, k) - _energy(S - h * dS, Z - h * dZ, k)) / (2 * h)
        r = float(np.linalg.norm(S))
        u = S / r
        exact = (k[2] + k[3] * r) * (-k[0] * math.sqrt(r) - k[1] * r + float(u @ xi))
        assert fd == pytest.approx(exact, rel=1e-6, abs=1e-9)


def _comparison_peak(k2, k3, k4, z):
    """Independent peak of the worst case of the comparison, in time (normalised units):
    r' = A(E, r) - w0(r), E' = -K w0(r) from (r_L, E0), until r' = 0 (RK45, tight tolerances)."""
    sL = 2 / (1 + math.sqrt(1 + 4 * k2))
    rL = sL * sL
    E0 = z * z / 2 + k3 * rL + k4 * rL * rL / 2

    def A(E, r):
        return math.sqrt(max(0.0, 2 * (E - k3 * r - k4 * r * r / 2)))

    def w0(r):
        return math.sqrt(r) + k2 * r - 1

    def f(t, y):
        r, E = y
        return [A(E, r) - w0(r), -(k3 + k4 * r) * w0(r)]

    def ev(t, y):
        return A(y[1], y[0]) - w0(y[0])
    ev.terminal, ev.direction = True, -1
    sol = solve_ivp(f, (0.0, 1e4), [rL, E0], events=ev, method="RK45", rtol=1e-10, atol=1e-13)
    return float(sol.y_events[0][0][0])


@pytest.mark.parametrize("kap", [(0.5, 0.3, 0.01, 1.2), (2.29, 4.67, 1e-5, 4.78), (0.0, 2.1, 0.1, 1.3),
                                 (0.07, 0.28, 0.0, 2.0)])
def test_euler_curve_is_above_the_independent_comparison_solution(kap):
    k2, k3, k4, z = kap
    peak = _comparison_peak(k2, k3, k4, z)
    R = energy_cascade(1.0, k2, k3, k4, 1.0, z)
    assert peak <= R <= peak * 1.01


def test_never_above_the_plain_cascade_and_vacuous_inputs():
    rng = np.random.default_rng(5)
    for _ in range(30):
        k1, k2, k3, k4, L = (float(x) for x in rng.uniform(0.05, 4, 5))
        Z = L * float(rng.uniform(1.0, 5.0))
        c = Z + L
        sq = (-k1 + math.sqrt(k1 * k1 + 4 * k2 * c)) / (2 * k2)
        assert energy_cascade(k1, k2, k3, k4, L, Z) <= sq * sq * (1 + 1e-6)
    assert energy_cascade(1.0, 0.0, 0.0, 0.0, 1.0, 1.0) == math.inf
    assert energy_cascade(1.0, 0.0, 1.0, 0.0, 1.0, math.nan) == math.inf


def _relay_peak(k, L, legs=12):
    """Scalar relay xi = L sign(s) from the equilibrium (0, L) of xi = -L (LSODA, events at s = 0)."""
    k1, k2, k3, k4 = k

    def f(t, y, sg):
        s, z = y
        sgs = math.copysign(1.0, s) if s != 0 else sg
        return [-k1 * math.copysign(math.sqrt(abs(s)), s) - k2 * s + z + L * sg, -k3 * sgs - k4 * s]
    y, sg, t0, smax = np.array([0.0, L]), 1.0, 0.0, 0.0
    for _ in range(legs):
        def ev(t, y, sg=sg):
            return y[0]
        ev.terminal, ev.direction = True, -sg
        T = 50 * (abs(y[1]) + 3 * L) / k3 + 10 * L / k1 ** 2
        sol = solve_ivp(f, (t0, t0 + T), y, args=(sg,), events=ev, rtol=1e-9, atol=1e-14 * (1 + L),
                        method="LSODA", max_step=T / 200)
        smax = max(smax, float(np.max(np.abs(sol.y[0]))))
        if sol.status != 1:
            break
        y = sol.y_events[0][0].copy()
        y[0], t0, sg = 0.0, sol.t_events[0][0], -sg
    return smax


@pytest.fixture(scope="module", params=CASES)
def cert(request):
    k, L = request.param
    # the global / gsta forms themselves: by default the loose ones are refined by region links
    # (theory.md §II.9), whose ||S|| bound may be another kind
    forms = None if k[0] == 30.0 else (["gsta"] if k[3] == 0 else ["3-state", "energy"])
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None), {"forms": forms})
    assert r.certified
    return k, L, r


def test_energy_cascade_is_reported_and_sound_against_the_relay(cert):
    k, L, r = cert
    c = r.certificate
    b = FORMS[c.form].bounds(c.exact)
    assert c.S_bound_kind == "energy-cascade"
    assert c.S_norm == pytest.approx(b.extra["S_energy"])
    assert b.extra["S_energy"] < min(b.extra["S_cascade_plain"], b.extra["S_section"], b.S_direct)
    peak = _relay_peak(k, L)
    assert peak <= c.S_norm
    # tight where the ||Z|| bound is (paper: 1.08x of the relay peak)
    if k[0] == 30.0:
        assert c.S_norm / peak < 1.1


def test_verify_rederives_the_energy_cascade(cert):
    k, L, r = cert
    fam = EllipsoidFamily()
    dist = DisturbanceBound(L=L, L_dot=None)
    data = fam.certificate_data(r, Gains(*k), dist)
    ok, why, _ = recheck_data(data, Gains(*k), dist)
    assert ok and "energy-cascade" in why
    data["claimed"]["S_norm"] = r.certificate.S_norm * 0.99          # below what P supports
    ok, why, _ = recheck_data(data, Gains(*k), dist)
    assert not ok and "tighter than the checked certificate" in why


def test_cross_check_attacks_it_from_rest():
    """Vector disturbances from the S = 0 states of {V <= 1} (the claim's invariant set)."""
    k, L = CASES[0]
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    kw = r.certificate.bounds_for_crosscheck()
    assert kw["S_ultimate_from_rest"] and kw["S_ultimate"] == pytest.approx(r.certificate.S_norm)
    cc = cross_check(Gains(*k), CertifiedBounds(**kw), quick=True)
    assert not cc.violations
    assert cc.worst["S_norm"] <= kw["S_ultimate"]
