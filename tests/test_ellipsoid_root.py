"""The level search's Newton steps: the solver's sensitivity d lam*/dt and the tangent bound.

The search (``ellipsoid.level_search.search``) steps on the level with the dual sensitivity
``dlam_dt`` of the max-margin SDP and trusts that the tangent at an infeasible level never
overshoots the root (lam*(t) is concave).  Both are checked here against independent
computations: central finite differences of the margin, and a plain bisection of the root.
"""
from __future__ import annotations

import math

import pytest

from gainsynth.families.ellipsoid import level_search as S
from gainsynth.families.ellipsoid.exact import Normalisation
from gainsynth.gains import Gains

PAPER = (30, 1, 0.5, 0.001)
L = 0.6062


def _sdp(k, name):
    nz = Normalisation.of(Gains(*k), L)
    form = next(f for f in S.forms_for(nz.kappa) if f.name == name)
    k2, k3, k4 = (float(x) for x in nz.kappa[1:])
    a2 = S.A2_RATIO * k2 * k3 if name == "3-state" else 0.0
    return S.sdp_for(form, nz.d2), (k2, k3, k4, k3, a2)


@pytest.mark.parametrize("name", ["3-state", "energy"])      # the affine fast path and the general one
@pytest.mark.parametrize("t", [1.03, 1.08])
def test_level_sensitivity_matches_finite_differences(name, t):
    sdp, theta = _sdp(PAPER, name)
    st, vals, lam, _ = sdp.solve(theta, level=t)
    assert st == "Solved" and lam < 0                        # the steep part, below the root
    h = 1e-4
    lp = sdp.solve(theta, level=t + h)[2]
    lm = sdp.solve(theta, level=t - h)[2]
    fd = (lp - lm) / (2 * h)
    assert fd > 0
    assert vals["dlam_dt"] == pytest.approx(fd, rel=1e-3)


def test_tangent_never_overshoots_the_root():
    sdp, theta = _sdp(PAPER, "3-state")

    def lam(t):
        return sdp.solve(theta, level=t)[2]
    lo, hi = 1.0, 4.0
    assert lam(hi) >= S.LAM_TARGET
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lam(mid) < S.LAM_TARGET else (lo, mid)
    root = hi
    for t in (1.02, 1.06, 1.1):
        _, vals, lm, _ = sdp.solve(theta, level=t)
        est = t + (S.LAM_TARGET - lm) / vals["dlam_dt"]
        assert t < est <= root * (1 + 1e-6)
        assert math.isfinite(est)


def test_start_law():
    assert S.r1_start(1e-4) == 1.0
    assert S.r1_start(0.04) == pytest.approx(S.R1_LAW / 0.2)


@pytest.mark.parametrize("r, t", [(1.0, 1.08), (0.5, 1.2), (2.0, 1.1)])
def test_alpha1_sensitivity_matches_finite_differences(r, t):
    # below the root, where the pattern search reads it to pick its direction
    sdp, theta = _sdp(PAPER, "3-state")
    theta = list(theta)
    theta[3] = r * theta[1]
    st, vals, lam, _ = sdp.solve(theta, level=t)
    assert st == "Solved" and lam < S.LAM_TARGET
    g = sdp.dlam_dtheta(vals, 3)
    h = 1e-4 * theta[1]
    up, down = list(theta), list(theta)
    up[3] += h
    down[3] -= h
    fd = (sdp.solve(up, level=t)[2] - sdp.solve(down, level=t)[2]) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-3, abs=1e-9)


def test_alpha1_sensitivity_only_on_the_affine_path():
    sdp, theta = _sdp(PAPER, "energy")
    _, vals, _, _ = sdp.solve(theta, level=1.05)
    assert sdp.dlam_dtheta(vals, 3) is None
