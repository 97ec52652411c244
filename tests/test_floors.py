"""Proven floors: an independent simulation of the admissible scenario reaches them,
and no certified bound is below them."""
import math

import numpy as np
import pytest

from gainsynth.floors import proven_floor_S, proven_floor_Z
from gainsynth.gains import PAPER_L

GAINS = [(30, 1, 0.5, 0.001), (10, 1, 0.5, 0.01), (5, 1, 1, 0.1), (30, 0, 0.5, 0)]


def _flip_scenario_max_s(L, k1, k2, k3, k4, dt=1e-6, T=None):
    """Scalar run from the equilibrium (s, z) = (0, L) of xi = -L after xi flips to +L (RK2)."""
    s, z = 0.0, L
    T = T or 4 * L / k3
    best = 0.0
    f = lambda s, z: (-k1 * math.copysign(math.sqrt(abs(s)), s) - k2 * s + z + L,
                      -k3 * (1.0 if s > 0 else (-1.0 if s < 0 else 0.0)) - k4 * s)
    for _ in range(int(T / dt)):
        a1, b1 = f(s, z)
        a2, b2 = f(s + dt * a1, z + dt * b1)
        s, z = s + 0.5 * dt * (a1 + a2), z + 0.5 * dt * (b1 + b2)
        best = max(best, s)
        if s > 0 and z < -L:   # past the peak for good
            break
    return best


@pytest.mark.parametrize("k", GAINS[:2])
def test_simulated_scenario_reaches_the_floor(k):
    floor = proven_floor_S(PAPER_L, *k)
    assert floor > 0
    assert _flip_scenario_max_s(PAPER_L, *k, dt=2e-6) >= floor


def test_floor_is_monotone_in_each_gain():
    base = proven_floor_S(PAPER_L, 10, 1, 0.5, 0.01)
    for i in range(4):
        k = [10, 1, 0.5, 0.01]
        k[i] *= 2
        assert proven_floor_S(PAPER_L, *k) <= base * (1 + 1e-9)


@pytest.mark.parametrize("k", GAINS[:3])
def test_no_certified_bound_is_below_the_floors(k):
    from gainsynth.families.ellipsoid import EllipsoidFamily
    from gainsynth.gains import Disturbance, Gains
    r = EllipsoidFamily().certify(Gains(*k), Disturbance(L=PAPER_L, L_dot=None))
    assert r.certified
    assert r.certificate.S_norm >= proven_floor_S(PAPER_L, *k)
    assert r.certificate.Z_norm >= proven_floor_Z(PAPER_L)
