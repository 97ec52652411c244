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

    def f(s, z):
        return (-k1 * math.copysign(math.sqrt(abs(s)), s) - k2 * s + z + L,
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
    from gainsynth.gains import DisturbanceBound, Gains
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=PAPER_L, L_dot=None))
    assert r.certified
    assert r.certificate.S_norm >= proven_floor_S(PAPER_L, *k)
    assert r.certificate.Z_norm >= proven_floor_Z(PAPER_L)


def test_floor_is_positive_where_the_old_T_grid_was_vacuous():
    # large k4 L: c(T) = (k3 + 2 k4 L T) T reaches 2L long before 2L/k3, so a uniform T grid on
    # (0, 2L/k3) had no admissible point and the floor came out 0.0 (it says nothing)
    k, L = (4.288, 3.472, 0.07367, 3.314), 2.693
    floor = proven_floor_S(L, *k)
    assert floor is not None and floor > 0
    assert _flip_scenario_max_s(L, *k, dt=1e-5, T=3.0) >= floor


def test_floor_is_none_or_positive_never_zero():
    assert proven_floor_S(0.5, 1, 0, 0, 0) is None          # k3 = 0 is outside the loop's class
    rng = np.random.default_rng(7)
    for _ in range(40):
        k = (10 ** rng.uniform(0, 2), 10 ** rng.uniform(-2, 1), 10 ** rng.uniform(-1.3, 1.3),
             10 ** rng.uniform(-4, 0.7))
        f = proven_floor_S(rng.uniform(0.05, 3), *k)
        assert f is not None and f > 0


def _full_grid_floor(L, k1, k2, k3, k4, t_per_octave=4, s_per_octave=64):
    """The floor's definition evaluated on the whole (T, s) grid at once (no pruning)."""
    T_max = ((-k3 + np.sqrt(k3 * k3 + 16 * k4 * L * L)) / (4 * k4 * L)) if k4 > 0 else 2 * L / k3
    i_hi = int(np.ceil(t_per_octave * np.log2(T_max)))
    T = 2.0 ** (np.arange(i_hi - 40 * t_per_octave, i_hi + 1) / t_per_octave)
    top = 2 * L - (k3 + k4 * 2 * L * T) * T
    keep = (top > 0) & (T < T_max)
    T, top = T[keep], top[keep]
    best = 0.0
    for Ti, ti in zip(T, top):
        s = 2 * L * Ti * 2.0 ** (-np.arange(30 * s_per_octave, -1, -1) / s_per_octave)
        g = ti - k1 * np.sqrt(s) - k2 * s
        h = np.diff(np.concatenate([[0.0], s]))
        t_up = np.cumsum(np.where(g > 0, h / np.where(g > 0, g, 1.0), np.inf))
        ok = t_up <= Ti
        if ok.any():
            best = max(best, float(s[ok][-1]))
    return best or None


def test_pruned_floor_equals_the_full_grid():
    rng = np.random.default_rng(11)
    for _ in range(25):
        k = (10 ** rng.uniform(0, 2), 10 ** rng.uniform(-2, 1), 10 ** rng.uniform(-1.3, 1.3),
             10 ** rng.uniform(-4, 0.7))
        L = rng.uniform(0.05, 3)
        assert proven_floor_S(L, *k) == _full_grid_floor(L, *k)
