"""`gainsynth search` from the command line."""
import json


def test_search_finds_certified_gains(run_cli):
    code, out, err = run_cli("search", "--k1", "10:30", "--k3", 0.5, "--target-S", 3e-3, "--budget", 5, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["found"] and d["best"][0]["S_norm"] <= 3e-3
    assert d["best"][0]["evidence"]["verification"]["exact"] is True


def test_unreachable_target_exits_1_quickly(run_cli):
    code, out, _ = run_cli("search", "--k1", "5:30", "--k3", 0.5, "--target-S", 1e-6)
    assert code == 1 and "unreachable" in out


def test_contradictory_bounds_exit_2(run_cli):
    code, _, err = run_cli("search", "--k1-min", 40, "--k1-max", 5)
    assert code == 2 and "contradictory bounds for k1" in err
