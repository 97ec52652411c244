import math
import numpy as np
from scipy.integrate import solve_ivp

from gainsynth.lemma1 import (ellipsoid_entry_time, lemma1_bound, lemma1_entry_time,
                              lemma1_envelope)


def test_envelope_matches_ode():
    g, b, V0 = 0.7, 0.3, 5.0
    sol = solve_ivp(lambda t, v: -g * v + b, (0, 10), [V0], dense_output=True, rtol=1e-10, atol=1e-12)
    t = np.linspace(0, 10, 50)
    assert np.allclose(lemma1_envelope(t, V0, g, b), sol.sol(t)[0], rtol=1e-7)


def test_bound_and_entry_time():
    a1, a2, g, b, x0 = 0.5, 2.0, 0.7, 0.3, 3.0
    t = np.linspace(0, 20, 200)
    env = lemma1_envelope(t, a2 * x0, g, b) / a1
    assert np.allclose(lemma1_bound(t, x0, a1, a2, g, b), env)
    mu = 2 * b / (g * a1)
    T = lemma1_entry_time(mu, x0, a1, a2, g, b)
    assert abs(lemma1_bound(T, x0, a1, a2, g, b) - mu) < 1e-9
    assert lemma1_entry_time(0.5 * b / (g * a1), x0, a1, a2, g, b) == math.inf


def test_ellipsoid_entry_time_vs_ode():
    a1, a2, lam, V0 = 0.05, 0.01, 0.2, 40.0
    f = lambda t, v: [-(a1 * math.sqrt(lam / v[0]) + a2) * (v[0] - 1)]
    ev = lambda t, v: v[0] - 1.01
    ev.terminal = True
    sol = solve_ivp(f, (0, 1e5), [V0], events=ev, rtol=1e-10, atol=1e-12)
    T = ellipsoid_entry_time(V0, a1, a2, lam, 1.01)
    assert abs(T - sol.t_events[0][0]) < 1e-5 * T
