"""Identities behind the k2 > 0, k4 = 0 route of docs/theory.md §II.8 (no certificate is built yet):
checked by central finite differences of V and E along the closed loop (44) itself."""
import numpy as np
import pytest

from gainsynth.closed_loop import rhs
from gainsynth.gains import Gains


def _draw(rng):
    k = (rng.uniform(0.5, 30), rng.uniform(0.1, 5), rng.uniform(0.1, 5), 0.0)
    S = rng.normal(size=3) * rng.uniform(0.01, 3)
    return k, S, rng.normal(size=3), rng.normal(size=3)


def _fd(fun, k, S, Z, xi, h=1e-6):
    dS, dZ = rhs(S, Z, xi, Gains(*k))
    return (fun(S + h * dS, Z + h * dZ) - fun(S - h * dS, Z - h * dZ)) / (2 * h)


@pytest.mark.parametrize("seed", range(5))
def test_vdot_in_generalized_sta_coordinates(seed):
    """V = [phi; Z]' P [phi; Z] with phi = (r^-1/2 + beta) S, beta = k2/k1:
    V' = phi'(r) [zeta'(A(kappa)'P + P A(kappa)) zeta + 2 zeta'P e1 b] + 2 p12 g(r)(|Z_perp|^2 + xi_perp'Z_perp),
    zeta = (rho, a), rho = s + beta r, phi'(r) = 1/(2s) + beta, g = 1/s + beta, kappa = k3/(phi' rho) in (0, 2k3]."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        k, S, Z, xi = _draw(rng)
        k1, k2, k3, _ = k
        beta = k2 / k1
        P = np.array([[rng.uniform(0.5, 2), rng.uniform(-0.5, 0.5)], [0.0, rng.uniform(0.5, 2)]])
        P[1, 0] = P[0, 1]

        def V(S, Z, P=P, beta=beta):
            phi = (np.linalg.norm(S) ** -0.5 + beta) * S
            return P[0, 0] * phi @ phi + 2 * P[0, 1] * phi @ Z + P[1, 1] * Z @ Z
        r = np.linalg.norm(S)
        u, s = S / r, r ** 0.5
        rho, a, b = s + beta * r, u @ Z, u @ xi
        Zp, xp = Z - a * u, xi - b * u
        dphi, g = 0.5 / s + beta, 1 / s + beta
        kap = k3 / (dphi * rho)
        assert 0 < kap <= 2 * k3 * (1 + 1e-12)
        A = np.array([[-k1, 1.0], [-kap, 0.0]])
        zeta = np.array([rho, a])
        formula = (dphi * (zeta @ (A.T @ P + P @ A) @ zeta + 2 * (P @ zeta)[0] * b)
                   + 2 * P[0, 1] * g * (Zp @ Zp + xp @ Zp))
        assert _fd(V, k, S, Z, xi) == pytest.approx(formula, rel=1e-6, abs=1e-8)


def test_energy_identity_for_k4_zero():
    """E = k3 ||S|| + ||Z||^2/2 has E' = k3 (-k1 s - k2 r + u'xi) exactly when k4 = 0."""
    rng = np.random.default_rng(11)
    for _ in range(100):
        k, S, Z, xi = _draw(rng)
        k1, k2, k3, _ = k
        r = np.linalg.norm(S)

        def E(S, Z, k3=k3):
            return k3 * np.linalg.norm(S) + 0.5 * Z @ Z
        want = k3 * (-k1 * r ** 0.5 - k2 * r + (S / r) @ xi)
        assert _fd(E, k, S, Z, xi) == pytest.approx(want, rel=1e-6, abs=1e-8)
