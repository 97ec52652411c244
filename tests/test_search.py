import pytest

from gainsynth.errors import BadInputError
from gainsynth.gains import DisturbanceBound
from gainsynth.search import search_gains


def test_contradictory_bounds():
    with pytest.raises(BadInputError):
        search_gains(DisturbanceBound(), k_bounds={"k1": (10, 5)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001})


def test_unreachable_target_below_floor():
    r = search_gains(DisturbanceBound(), k_bounds={"k1": (5, 30)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001},
                     target_S=1e-6)
    assert not r.found and "unreachable" in r.reason and r.evaluations == 0


def test_target_between_floor_and_certifiable_is_reported_not_reached():
    from gainsynth.floors import proven_floor_S
    floor = proven_floor_S(DisturbanceBound().L, 12, 1, 0.5, 0.001)
    r = search_gains(DisturbanceBound(), k_bounds={"k1": (10, 12)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001},
                     target_S=floor * 1.0001, budget=3, grid_points=2)
    assert not r.found and "does not reach" in r.reason and r.evaluations <= 3


def test_achievable_target():
    r = search_gains(DisturbanceBound(), k_bounds={"k1": (10, 30)}, fixed={"k2": 1, "k3": 0.5, "k4": 0.001},
                     target_S=5e-3, budget=6, grid_points=2)
    assert r.found, r.reason
    assert r.best and r.best[0].S_norm <= 5e-3
    assert r.best[0].result.evidence["verification"]["exact"] is True
