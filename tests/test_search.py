import pytest

from gainsynth.errors import BadInputError
from gainsynth.gains import Disturbance
from gainsynth.search import search_gains


def test_contradictory_bounds():
    with pytest.raises(BadInputError):
        search_gains(Disturbance(), k_bounds={"k1": (10, 5)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001})


def test_unreachable_target_below_floor():
    r = search_gains(Disturbance(), k_bounds={"k1": (5, 30)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001},
                     target_S=1e-6)
    assert not r.found and "floor" in r.reason


def test_achievable_target():
    r = search_gains(Disturbance(), k_bounds={"k1": (10, 30)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001},
                     target_S=5e-3, budget=6, grid_points=2)
    assert r.found, r.reason
    assert r.best and r.best[0].S_norm <= 5e-3
    assert r.best[0].result.evidence["verification"]["exact"] is True
