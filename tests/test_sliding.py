"""Tests of the batched simulator of (44) and of the disturbance library."""
from __future__ import annotations

import numpy as np
import pytest

from gainsynth.errors import BadInputError
from gainsynth.gains import PAPER_GAINS, PAPER_L, PAPER_L_DOT, Gains
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation import sliding as sl
from gainsynth.simulation.adversary import search_adversary

PAPER = Gains(*PAPER_GAINS)
L = PAPER_L


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    sl.warmup()


# ---------------------------------------------------------------- analytic special cases
@pytest.mark.parametrize("method", ["implicit", "rk4"])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_origin_stays_at_origin_without_nan(method, backend):
    r = sl.simulate(PAPER, dist.zero(1.0), np.zeros(3), np.zeros(3), t_final=0.05, dt=1e-3,
                    method=method, backend=backend, record_every=1)
    assert np.all(r.trajectory["S"] == 0.0) and np.all(r.trajectory["Z"] == 0.0)
    assert r["nan_step"][0] == -1
    assert np.all(np.isfinite(r.S_final)) and np.all(np.isfinite(r.Z_final))


def test_undisturbed_paper_loop_converges_to_zero():
    S0 = np.array([[0.5, -0.2, 0.1], [1e-3, 0, 0], [0, 0, 0]])
    Z0 = np.array([[0.3, 0.4, -0.5], [0, -1.0, 0], [0.8, 0, 0]])
    r = sl.simulate(PAPER, dist.zero(1.0), S0, Z0, t_final=20.0, t_steady=15.0)
    # finite-time convergence: the implicit step slides exactly, S = Z = 0 at the end
    assert np.all(r["max_S_steady"] == 0.0)
    assert np.all(r["max_Z_steady"] < 1e-12)
    assert np.all(r["max_S"] > 0)  # the runs did move (the initial states were not at rest)


def test_constant_disturbance_slides_with_Z_equal_minus_xi():
    d = np.array([1.0, 2.0, -2.0]) / 3.0
    r = sl.simulate(PAPER, dist.constant(L, d), np.zeros(3), np.zeros(3), t_final=10.0)
    np.testing.assert_allclose(r.Z_final[0], -L * d, rtol=0, atol=1e-12)
    assert r["max_S_steady"][0] == 0.0


# ---------------------------------------------------------------- accuracy / convergence in dt
def _paper_stats(dt, method="implicit", S0=(0.0, 0, 0), Z0=(0.0, 0, 0)):
    r = sl.simulate(PAPER, dist.paper_sinusoid(L), np.array(S0), np.array(Z0), t_final=30.0,
                    t_steady=20.0, dt=dt, method=method)
    return r["max_S_steady"][0], r["max_Z_steady"][0], r["mean_S_steady"][0]


def test_convergence_in_dt_implicit():
    ref = np.array(_paper_stats(2e-5))
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        errs.append(np.max(np.abs(np.array(_paper_stats(dt)) - ref) / ref))
    # the error decreases with dt and is far below the cross-check tolerance at DEFAULT_DT
    assert errs[0] > errs[2]
    assert errs[2] < 2e-3
    assert errs[0] < 2e-2


def test_rk4_and_implicit_agree_as_dt_shrinks():
    imp = np.array(_paper_stats(2e-5))
    rk_coarse = np.array(_paper_stats(2.5e-4, "rk4"))
    rk_fine = np.array(_paper_stats(2.5e-5, "rk4"))
    e_coarse = np.abs(rk_coarse - imp) / imp
    e_fine = np.abs(rk_fine - imp) / imp
    assert np.all(e_fine < e_coarse)
    assert np.max(e_fine) < 1e-2


def test_paper_sinusoid_keeps_a_residual_in_S():
    s_max, z_max, s_mean = _paper_stats(sl.DEFAULT_DT)
    # L_dot = 2.12 > k3 = 0.5: no sliding, ||S|| oscillates at the 1e-4 scale
    assert 1e-5 < s_mean < s_max < 1e-3
    assert 0.1 < z_max < L


def test_small_L_dot_and_big_k3_converges_exactly():
    g = Gains(30.0, 1.0, 2.0, 0.001)
    d = dist.paper_sinusoid(0.5, omega=1.0)  # L_dot = 0.5 < k3 = 2
    r = sl.simulate(g, d, np.array([0.3, 0.0, 0.0]), np.zeros(3), t_final=20.0, t_steady=10.0)
    assert r["max_S_steady"][0] == 0.0
    assert r["max_S"][0] > 0.1


# ---------------------------------------------------------------- backends agree
def test_numba_and_numpy_backends_agree():
    P = np.array([[1.0, 0.1, -0.2], [0.1, 2.0, 0.0], [-0.2, 0.0, 1.5]])
    ds = [dist.paper_sinusoid(L), dist.square_wave(L, 0.7, (1, 2, 3)), dist.rotating(L, 2.0),
          dist.random_switching(L, 0.3, seed=4), dist.against_Z(L), dist.along_S(L),
          dist.against_lyapunov(L, P), dist.mixed_feedback(L, 0.3, -0.8, 0.2),
          dist.rate_limited(dist.square_wave(L, 1.0), 1.5)]
    S0 = np.array([[0.2, -0.1, 0.05], [0.0, 0.0, 0.0]])
    Z0 = np.array([[0.1, 0.5, -0.3], [0.7, 0.0, 0.0]])
    for method in ("implicit", "rk4"):
        a = sl.simulate(PAPER, ds, S0, Z0, t_final=0.6, dt=1e-3, P=P, gamma=0.3, method=method, backend="numba")
        b = sl.simulate(PAPER, ds, S0, Z0, t_final=0.6, dt=1e-3, P=P, gamma=0.3, method=method, backend="numpy")
        np.testing.assert_allclose(a.S_final, b.S_final, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(a.Z_final, b.Z_final, rtol=1e-8, atol=1e-12)
        for name in ("max_S_steady", "max_Z_steady", "V0", "max_xi", "max_S", "max_Z"):
            np.testing.assert_allclose(a[name], b[name], rtol=1e-8, err_msg=name)


def test_naive_loop_matches_batch():
    d = dist.square_wave(L, 1.3, (0.0, 1.0, 1.0))
    S, Z, mx = sl.naive_step_loop(PAPER, d, [0.1, 0, 0], [0, 0, 0.2], t_final=2.0, dt=1e-3)
    r = sl.simulate(PAPER, d, np.array([0.1, 0, 0]), np.array([0, 0, 0.2]), t_final=2.0, dt=1e-3, t_steady=1.0)
    np.testing.assert_allclose(r.S_final[0], S, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(r.Z_final[0], Z, rtol=1e-9, atol=1e-15)
    assert r["max_S_steady"][0] == pytest.approx(mx, rel=1e-9)


# ---------------------------------------------------------------- Lyapunov helpers
def test_lyapunov_V_matches_kronecker_form():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    P = A @ A.T + np.eye(3)
    S, Z = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    zeta = np.concatenate([S / np.sqrt(np.linalg.norm(S, axis=1))[:, None], S, Z], axis=1)
    ref = np.einsum("ni,ij,nj->n", zeta, np.kron(P, np.eye(3)), zeta)
    np.testing.assert_allclose(sl.lyapunov_V(P, S, Z), ref, rtol=1e-12)
    assert sl.lyapunov_V(P, np.zeros(3), np.array([1.0, 0, 0])) == pytest.approx(P[2, 2])
    t = sl.scale_to_level(P, S, Z, 2.5)
    np.testing.assert_allclose(sl.lyapunov_V(P, t[:, None] * S, t[:, None] * Z), 2.5, rtol=1e-12)


def test_envelope_statistics_flag_a_too_fast_rate():
    P = np.diag([1.0, 1.0, 1.0])
    S0 = np.array([[0.0, 0.0, 0.0]])
    Z0 = np.array([[3.0, 0.0, 0.0]])  # V0 = 9, must take >= 3/k3 = 6 s to shrink Z
    slow = sl.simulate(PAPER, dist.zero(1.0), S0, Z0, t_final=10.0, P=P, gamma=1e-3)
    fast = sl.simulate(PAPER, dist.zero(1.0), S0, Z0, t_final=10.0, P=P, gamma=50.0)
    assert slow["max_env_excess"][0] <= 0.0
    assert fast["max_env_excess"][0] > 1.0
    assert 0 < fast["t_enter"][0] < 10.0


# ---------------------------------------------------------------- disturbances
def _samples(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 50, n)
    S = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 1, (n, 1))
    Z = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 1, (n, 1))
    S[:5] = 0.0
    Z[5:10] = 0.0
    return t, S, Z


@pytest.mark.parametrize("name", dist.available())
def test_every_registered_disturbance_respects_its_norm_bound(name):
    opts = {"grad-V": {"P": np.array([[2.0, 0.3, -0.5], [0.3, 1.0, 0.1], [-0.5, 0.1, 0.8]])},
            "sine": {"amplitudes": [1.0, 2.0, 3.0], "omegas": [1.0, 2.0, 3.0]}}.get(name, {})
    d = dist.make(name, 0.7, **opts)
    t, S, Z = _samples()
    xi = d(t, S, Z)
    assert xi.shape == S.shape and np.all(np.isfinite(xi))
    assert np.max(np.linalg.norm(xi, axis=-1)) <= 0.7 * (1 + 1e-12)
    if d.L_dot is not None:  # time-only, smooth: finite-difference rate within L_dot
        tt = np.linspace(0, 20, 200001)
        x = d(tt, np.zeros((tt.size, 3)), np.zeros((tt.size, 3)))
        rate = np.linalg.norm(np.diff(x, axis=0), axis=-1) / np.diff(tt)
        assert np.max(rate) <= d.L_dot * (1 + 1e-6) + 1e-12


def test_library_members_respect_bounds_in_simulation():
    P = np.array([[2.0, 0.3, -0.5], [0.3, 1.0, 0.1], [-0.5, 0.1, 0.8]])
    for L_dot in (None, 1.3):
        lib = dist.library(L, L_dot=L_dot, P=P, quick=False)
        r = sl.simulate(PAPER, lib, np.array([[0.1, 0, 0]]), np.array([[0, 0.5, 0]]), t_final=6.0, dt=1e-3)
        assert np.all(r["max_xi"] <= L * (1 + 1e-12))
        if L_dot is not None:  # every member respects the derivative bound too
            assert np.all(r["max_xi_rate"] <= L_dot * (1 + 1e-9))
            assert all(d.L_dot is not None and d.L_dot <= L_dot * (1 + 1e-12) for d in lib)


def test_paper_sinusoid_is_the_papers_disturbance():
    d = dist.paper_sinusoid(PAPER_L)
    t = np.linspace(0, 3, 7)
    np.testing.assert_allclose(d(t, np.zeros((7, 3)), np.zeros((7, 3))),
                               np.repeat(0.35 * np.sin(3.5 * t)[:, None], 3, axis=1), rtol=1e-12)
    assert d.L_dot == pytest.approx(PAPER_L_DOT)


def test_feedback_adversaries_point_where_documented():
    S = np.array([[0.0, 2.0, 0.0]])
    Z = np.array([[0.0, 0.0, -3.0]])
    np.testing.assert_allclose(dist.against_Z(0.5)(0.0, S, Z), [[0, 0, 0.5]])
    np.testing.assert_allclose(dist.along_S(0.5)(0.0, S, Z), [[0, 0.5, 0]])
    # grad-V direction vs finite differences of V in S
    P = np.array([[2.0, 0.3, -0.5], [0.3, 1.0, 0.1], [-0.5, 0.1, 0.8]])
    rng = np.random.default_rng(1)
    S, Z = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    h = 1e-6
    g = np.stack([(sl.lyapunov_V(P, S + h * e, Z) - sl.lyapunov_V(P, S - h * e, Z)) / (2 * h) for e in np.eye(3)], -1)
    xi = dist.against_lyapunov(1.0, P)(0.0, S, Z)
    np.testing.assert_allclose(xi, g / np.linalg.norm(g, axis=-1, keepdims=True), atol=1e-6)


def test_unknown_disturbance_name_is_a_bad_input():
    with pytest.raises(BadInputError, match="unknown disturbance 'nope'.*known: "):
        dist.make("nope", 1.0)
    with pytest.raises(BadInputError):
        dist.make("square", -1.0)
    with pytest.raises(BadInputError):
        dist.square_wave(1.0, 1.0, (0, 0, 0))


def test_bad_simulation_inputs():
    with pytest.raises(BadInputError):
        sl.simulate(PAPER, dist.zero(1.0), np.zeros(2))
    with pytest.raises(BadInputError):
        sl.simulate(PAPER, dist.zero(1.0), np.zeros(3), method="euler")
    with pytest.raises(BadInputError):
        sl.simulate(PAPER, dist.zero(1.0), np.zeros(3), P=-np.eye(3))
    with pytest.raises(BadInputError):
        sl.simulate(PAPER, [dist.zero(1.0)] * 2, np.zeros((3, 3)), pairing="zip")


def test_adversary_search_beats_its_initial_guess():
    res = search_adversary(PAPER, L, objective="S_norm", family="square", budget=120, seed=1,
                                t_final=8.0, t_steady=4.0)
    assert res.n_runs <= 120 + 7 * 6
    # a square wave of norm L drives ||Z + xi|| towards 2L: ||S|| of order (2L/k1)^2 is reachable
    assert res.value > 0.3 * (2 * L / PAPER.k1) ** 2
    r = sl.simulate(PAPER, res.best, np.zeros(3), np.zeros(3), t_final=8.0, t_steady=4.0, dt=1e-3)
    assert r["max_S_steady"][0] == pytest.approx(res.value, rel=1e-9)
    assert r["max_xi"][0] <= L * (1 + 1e-12)
