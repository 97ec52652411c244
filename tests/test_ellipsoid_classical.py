"""Classical super-twisting (k2 = 0 and/or k4 = 0): the 2-state and energy forms."""
import math
from fractions import Fraction

import numpy as np
import pytest

from gainsynth.closed_loop import rhs
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
from gainsynth.families._blocks import ellipsoid_forms
from gainsynth.gains import DisturbanceBound, Gains, PAPER_L

CASES = [((30, 0, 0.5, 0), "2-state"), ((30, 0, 0.5, 0.001), "energy"), ((5, 0, 1, 0), "2-state"),
         ((1, 0, 0.1, 0), "2-state")]

def verify_exact_data(ex):
    """The family's re-check of in-memory data: rebuilt from the form's free variables, then verified."""
    return recheck(FORMS[ex["form"]], ex)


@pytest.fixture(scope="module")
def results():
    fam = EllipsoidFamily()
    return {k: fam.certify(Gains(*k), DisturbanceBound()) for k, _ in CASES}


@pytest.mark.parametrize("k,form", CASES)
def test_certified_exactly(results, k, form):
    r = results[k]
    assert r.certified, r.reason
    ev = r.evidence
    assert ev["form"] == form
    assert ev["verification"]["exact"] is True and ev["verification"]["zero_rows_exact"] is True
    assert ev["alpha2"] == 0 and ev["alpha1"] > 0
    assert ev["lemma1"]["available"] is False and ev["lemma1"]["gamma"] == 0
    cert = r.certificate
    assert cert.Z_norm >= PAPER_L                       # proved floor: no Z bound below L
    assert cert.Z_norm <= 1.25 * PAPER_L
    assert verify_exact_data(cert.exact).passed
    if form == "2-state":
        P = cert.exact["P"]
        assert P[1][1] == 0 and P[0][1] == 0 and P[1][2] == 0
        b = cert.bounds_for_crosscheck()               # the simulator checks the 2-state V too
        assert b["P"] is not None and b["gamma"] is None
    else:
        assert cert.exact["P"][1][2] == 0
        assert cert.exact["P"][1][1] == Fraction(cert.exact["k"][3]) * cert.exact["P"][2][2]
    # entry time: finite from the r^(-1/2) weight, closed form equals the quadrature
    S0, Z0 = np.array([0.5, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])
    T = cert.entry_time(S0, Z0, 1.01)
    assert math.isfinite(T) and T > 0
    assert abs(T - cert.entry_time_closed_form(cert.V(S0, Z0), 1.01)) <= 1e-6 * T


def test_tampered_zero_row_fails(results):
    ex = dict(results[(30, 0, 0.5, 0)].certificate.exact)
    tau = list(ex["tau"])
    tau[1] = Fraction(1, 10**9)                         # tau2 > 0 breaks the zero perp row
    rep = verify_exact_data(dict(ex, tau=tuple(tau)))
    assert not rep.passed
    P = [row[:] for row in ex["P"]]
    P[1][1] = Fraction(1, 10**6)                        # an s^2 entry: zero rows no longer zero
    assert not verify_exact_data(dict(ex, P=P)).passed


def _V(P, S, Z):
    r = np.linalg.norm(S)
    z = [S / math.sqrt(r), S, Z]
    return sum(P[i][j] * z[i] @ z[j] for i in range(3) for j in range(3))


@pytest.mark.parametrize("k", [(30, 0, 0.5, 0), (30, 0, 0.5, 0.001), (5, 0, 1, 0)])
def test_split_of_structured_P_vs_finite_differences(k):
    """V-dot split (radial forms, alpha = tau = 0) for the 2-state / energy P patterns."""
    rng = np.random.default_rng(3)
    g = Gains(*k)
    for _ in range(20):
        p11, p33 = rng.uniform(0.5, 2, size=2)
        p13 = rng.uniform(-0.3, 0.3)
        p12 = 0.0 if k[3] == 0 else rng.uniform(-0.1, 0.1)
        P = np.array([[p11, p12, p13], [p12, k[3] * p33, 0.0], [p13, 0.0, p33]])
        S, Z, xi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        h = 1e-6
        dS, dZ = rhs(S, Z, xi, g)
        fd = (_V(P, S + h * dS, Z + h * dZ) - _V(P, S - h * dS, Z - h * dZ)) / (2 * h)
        r = np.linalg.norm(S); s = math.sqrt(r); u = S / r
        a, b = u @ Z, u @ xi
        Zp, xp = Z - a * u, xi - b * u
        x = np.array([1, s, s * s, a, b, s * b])
        Qw, Qu, Piw, Piu = (np.array(M, float) for M in ellipsoid_forms(g.as_tuple(), 0.0, 0.0, 0.0, P,
                                                                         (0, 0, 0, 0)))
        zp = np.linalg.norm(Zp); c = xp @ Zp / zp
        y = np.array([zp, c])
        sp = x @ Qw @ x / s + x @ Qu @ x + y @ Piw @ y / s + y @ Piu @ y
        assert abs(fd - sp) <= 1e-7 * max(1.0, abs(sp))
        if k[1] == 0 and k[3] == 0:
            # 2-state: the unweighted part vanishes identically (theory.md §II.2b)
            assert np.allclose(Qu, 0) and np.allclose(Piu, 0)


def _square(t, L):
    return L * np.sign(np.sin(3.5 * t) + 1e-300) * np.ones(3) / math.sqrt(3)


@pytest.mark.parametrize("k", [(30, 0, 0.5, 0), (30, 0, 0.5, 0.001)])
@pytest.mark.parametrize("kind", ["sin", "square"])
def test_simulation_stays_inside_bounds(results, k, kind):
    cert = results[k].certificate
    g = Gains(*k)
    S, Z = np.array([1e-3, 0.0, 0.0]), np.array([-0.3, 0.2, 0.1])
    assert cert.V(S, Z) <= 1.0
    dt, Vmax, Zmax, Smax = 2e-5, 0.0, 0.0, 0.0
    for i in range(40000):
        t = i * dt
        xi = 0.35 * np.sin(3.5 * t) * np.ones(3) if kind == "sin" else _square(t, PAPER_L)
        dS, dZ = rhs(S, Z, xi, g)
        S, Z = S + dt * dS, Z + dt * dZ
        if np.linalg.norm(S) > 0:
            Vmax = max(Vmax, cert.V(S, Z))
        Zmax = max(Zmax, float(np.linalg.norm(Z)))
        Smax = max(Smax, float(np.linalg.norm(S)))
    assert Vmax <= 1.0 + 1e-3                       # Euler chattering at the 1e-3 level
    assert Zmax <= cert.Z_norm * (1 + 1e-3)
    assert Smax <= cert.S_direct
