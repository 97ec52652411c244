import math
from fractions import Fraction

import numpy as np
import pytest

from gainsynth.closed_loop import rhs
from gainsynth.families.ellipsoid import EllipsoidCertificate, EllipsoidFamily
from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
from gainsynth.families._blocks import (X_EXPS_ELLIPSOID, combine, ellipsoid_forms,
                                              multiplier_basis, multiplier_residual)
from gainsynth.families.ellipsoid.symbolic import check_split
from gainsynth.gains import DisturbanceBound, Gains, PAPER_GAINS, PAPER_L

def verify_exact_data(ex):
    """The family's re-check of in-memory data: rebuilt from the form's free variables, then verified."""
    return recheck(FORMS[ex["form"]], ex)


@pytest.fixture(scope="module")
def paper():
    return EllipsoidFamily().certify(Gains(*PAPER_GAINS), DisturbanceBound())


def _V(P, S, Z):
    r = np.linalg.norm(S)
    z = [S / math.sqrt(r), S, Z]
    return sum(P[i][j] * z[i] @ z[j] for i in range(3) for j in range(3))


def _split(P, k, S, Z, xi, a1=0.0, a2=0.0, tau=(0, 0, 0, 0), L2=0.0):
    r = np.linalg.norm(S)
    s = math.sqrt(r)
    u = S / r
    a, b = u @ Z, u @ xi
    Zp = Z - a * u
    xp = xi - b * u
    x = np.array([1, s, s * s, a, b, s * b])
    Qw, Qu, Piw, Piu = (np.array(M, float) for M in ellipsoid_forms(k, L2, a1, a2, P, tau))
    zp = np.linalg.norm(Zp)
    c = xp @ Zp / zp if zp > 0 else 0.0
    y = np.array([zp, c])
    dperp2 = xp @ xp - c * c
    return (x @ Qw @ x / s + x @ Qu @ x + y @ Piw @ y / s + y @ Piu @ y
            - (tau[2] * s + tau[3] * s * s) * (xp @ xp) - (tau[0] / s + tau[1]) * dperp2)


def test_split_symbolic():
    assert check_split()


def test_split_vs_finite_differences():
    rng = np.random.default_rng(0)
    g = Gains(*PAPER_GAINS)
    for _ in range(20):
        A = rng.normal(size=(3, 3))
        P = A @ A.T + np.eye(3)
        S, Z, xi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        h = 1e-6
        dS, dZ = rhs(S, Z, xi, g)
        fd = (_V(P, S + h * dS, Z + h * dZ) - _V(P, S - h * dS, Z - h * dZ)) / (2 * h)
        sp = _split(P, g.as_tuple(), S, Z, xi)
        assert abs(fd - sp) <= 1e-7 * max(1.0, abs(sp))


def test_multipliers_vanish_identically():
    rng = np.random.default_rng(1)
    B = multiplier_basis(X_EXPS_ELLIPSOID)
    c = rng.normal(size=len(B))
    N1 = np.array(combine(B, list(c), 0), float)
    N2 = np.array(combine(B, list(c), 1), float)
    for _ in range(50):
        r, a, b = rng.uniform(1e-3, 10), rng.normal(), rng.normal()
        s = math.sqrt(r)
        x = np.array([1, s, r, a, b, s * b])
        val = x @ N1 @ x / s + x @ N2 @ x
        assert abs(val) < 1e-9 * (1 + np.abs(N1).sum() + np.abs(N2).sum()) * (1 + r) ** 3
    res = multiplier_residual(B[3][0], B[3][1], X_EXPS_ELLIPSOID)
    assert all(v == 0 for v in res.values())


def test_paper_case_certified_and_exact(paper):
    assert paper.certified
    ev = paper.evidence
    assert ev["verification"]["exact"] is True
    assert set(ev["bounds"]) >= {"S_norm", "Z_norm", "S_bound_kind"}
    assert ev["bounds"]["S_bound_kind"] in ("direct", "cascade", "section", "energy-cascade")
    assert set(ev["lemma1"]) >= {"gamma", "beta", "lam_min_P", "lam_max_P"}
    assert ev["alpha1"] > 0 and ev["alpha2"] >= 0
    cert = paper.certificate
    assert isinstance(cert, EllipsoidCertificate)
    d = cert.bounds_for_crosscheck()
    assert set(d) >= {"L", "S_norm", "Z_norm", "P", "gamma", "beta"}  # + S_ultimate (cascade)
    # physical limits: no Z bound below L; S bound at least (L/k1)^2-ish
    assert cert.Z_norm >= PAPER_L
    assert cert.Z_norm <= 1.25 * PAPER_L
    assert cert.S_norm <= 1.25 * (2 * PAPER_L / 30) ** 2
    assert np.all(np.linalg.eigvalsh(cert.P) > 0)


def test_tampered_certificate_fails(paper):
    ex = dict(paper.certificate.exact)
    assert verify_exact_data(ex).passed
    P = [row[:] for row in ex["P"]]
    P[0][2] = P[2][0] = P[0][2] * Fraction(-1)       # flip the coupling sign
    bad = dict(ex, P=P)
    assert not verify_exact_data(bad).passed
    P = [row[:] for row in ex["P"]]
    P[0][2] = P[0][2] * 2                  # an asymmetric P is malformed data, not a certificate
    rep = verify_exact_data(dict(ex, P=P))
    assert not rep.passed and "P must be symmetric" in rep.failures[0]
    bad2 = dict(ex, alpha1=ex["alpha1"] * 50)
    assert not verify_exact_data(bad2).passed
    N1 = [row[:] for row in ex["N1"]]
    N1[1][1] += Fraction(1, 10**6)         # breaks the zero identity
    rep = verify_exact_data(dict(ex, N1=N1))
    assert not rep.passed and not rep.identity


def test_k2_positive_k4_zero_is_never_falsely_certified():
    # known gap (theory.md §II.2b): no structure of this family is strictly feasible to first
    # order; whatever the verdict, a certificate must carry the exact re-check
    r = EllipsoidFamily().certify(Gains(30, 1, 0.5, 0), DisturbanceBound())
    if r.certified:
        assert r.evidence["verification"]["exact"] is True
    else:
        assert "k4 = 0" in r.reason


def test_simulation_stays_inside(paper):
    cert = paper.certificate
    g = Gains(*PAPER_GAINS)
    S, Z = np.array([1e-3, 0, 0]), np.array([-0.3, 0.2, 0.1])
    dt = 2e-5
    Vmax = 0.0
    for i in range(20000):
        t = i * dt
        xi = 0.35 * np.sin(3.5 * t) * np.ones(3)
        dS, dZ = rhs(S, Z, xi, g)
        S, Z = S + dt * dS, Z + dt * dZ
        if np.linalg.norm(S) > 0:
            Vmax = max(Vmax, cert.V(S, Z))
    assert Vmax <= 1.0 + 1e-6
