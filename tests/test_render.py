"""Text output shows what the options asked for, and stays readable for huge numbers."""
import json

from gainsynth.cli.render import abbreviate


def test_prop1_solver_run_is_shown_in_text(run_cli):
    code, out, _ = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "-m", "prop1", "--prop1-solver", "SCS")
    assert code == 1
    assert "SCS says" in out and "lambda_min(P1)" in out and "rejected:" in out


def test_x0_prints_entry_time_and_T_bound(run_cli):
    code, out, _ = run_cli("certify", "--k", 30, 1, 5, 0.001, "--no-sim", "-m", "ellipsoid", "-m", "finite-time",
                           "--x0", 0.5, 0, 0, 0, 0, 0)
    assert code == 0
    assert "T_entry =" in out and "after at most T =" in out


def test_huge_witness_is_abbreviated_in_text_but_whole_in_json(run_cli):
    args = ("certify", "--k", "1e200", 1, "1e-100", 1, "-m", "prop1")
    code, out, _ = run_cli(*args)
    assert code == 1 and max(len(line) for line in out.splitlines()) < 300 and "digits)" in out
    code, out, _ = run_cli(*args, "--json")
    v = json.loads(out)["methods"]["prop1"]["evidence"]["witness"]["v"]
    assert max(len(x) for x in v) > 200


def test_abbreviate_keeps_short_and_rounds_long():
    assert abbreviate("-1/30") == "-1/30"
    long = "1" + "0" * 40 + "/3"
    assert abbreviate(long).startswith("3.33333e+39 (exact: 42 digits)")


def test_every_verdict_line_says_something(run_cli):
    """An unknown's verdict line carries the reason's first clause (it was empty); a certified
    finite-time without x0 shows its decay rate."""
    code, out, _ = run_cli("certify", "--k", "10", "1", "2.1217622392718742", "0.1", "--L", "0.5",
                           "--method", "finite-time")
    line = next(ln for ln in out.splitlines() if ln.startswith("*finite-time"))
    assert code == 1 and "unknown" in line and "decay rate is eps" in line
    code, out, _ = run_cli("certify", "--k", "30", "1", "5", "0.001", "--method", "finite-time", "--no-sim")
    line = next(ln for ln in out.splitlines() if ln.startswith("*finite-time"))
    assert code == 0 and "decay rate eps = " in line
