"""Exit codes mean one thing each: 0 certified, 1 not certified, 2 bad input, 3 internal error."""
import os
import subprocess
import sys

import pytest

from gainsynth import pipeline




def test_internal_error_is_exit_3_one_line_no_traceback(run_cli, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("kaboom")
    monkeypatch.setattr(pipeline, "run_methods", boom)
    code, out, err = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "--no-sim")
    assert code == 3
    assert err.startswith("internal error: RuntimeError: kaboom") and "Traceback" not in err
    assert "--debug" in err and len(err.strip().splitlines()) == 2


def test_debug_shows_the_traceback(run_cli, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("kaboom")
    monkeypatch.setattr(pipeline, "run_methods", boom)
    code, out, err = run_cli("--debug", "certify", "--k", 30, 1, 0.5, 0.001, "--no-sim")
    assert code == 3 and "Traceback" in err and "kaboom" in err


@pytest.mark.parametrize("method", ["prop1", "ellipsoid", "finite-time", "all"])
def test_explain_every_method(run_cli, method):
    code, out, err = run_cli("explain", method)
    assert code == 0 and out.strip() and not err


def test_save_to_a_directory_is_bad_input_before_any_work(run_cli, tmp_path, monkeypatch):
    def never(*a, **k):
        raise AssertionError("solved before checking --save")
    monkeypatch.setattr(pipeline, "run_methods", never)
    code, out, err = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "--no-sim", "--save", tmp_path)
    assert code == 2 and "is a directory" in err
    assert os.listdir(tmp_path) == []


def test_not_certified_is_exit_1(run_cli):
    code, out, _ = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "-m", "prop1", "--no-sim")
    assert code == 1 and "infeasible" in out


def test_version_and_short_help(run_cli):
    code, out, _ = run_cli("--version")
    assert code == 0 and out.startswith("gainsynth ")
    for cmd in ("certify", "verify", "explain", "sweep", "check", "report", "search", "simulate"):
        code, out, _ = run_cli(cmd, "-h")
        assert code == 0 and "Usage:" in out, cmd


def test_console_script_reports_internal_error_as_3():
    code = ("import gainsynth.pipeline as p\n"
            "def boom(*a, **k): raise ZeroDivisionError('x')\n"
            "p.run_methods = boom\n"
            "from gainsynth.cli import main\n"
            "main(['certify', '--k', '30', '1', '0.5', '0.001', '--no-sim'])\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 3 and "internal error: ZeroDivisionError" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("k", [("1e-300", 1, "1e-300", 0), ("1e300", 1, "1e300", 1)])
def test_extreme_gains_are_an_honest_unknown_not_a_crash(run_cli, k):
    code, out, err = run_cli("certify", "--k", *k, "--no-sim")
    assert code == 1 and "Traceback" not in out + err and "internal error" not in err
    assert "ellipsoid    unknown" in out and "prop1        infeasible" in out


def test_flag_for_a_method_not_run_names_the_flag(run_cli):
    for args, flag in ((("-m", "ellipsoid", "--prop1-solver", "SCS"), "--prop1-solver"),
                       (("-m", "prop1", "--form", "energy"), "--form")):
        code, _, err = run_cli("certify", "--k", 30, 1, 0.5, 0.001, *args)
        assert code == 2 and f"option {flag} applies to" in err and "---" not in err


def test_curve_variant_is_opt_in_and_said_so(run_cli):
    # k2 > 0 = k4, low k1: the plain gsta form fails (the region form, not asked for here, certifies
    # it); the reason names the opt-in flag (no 30-90 s wait)
    code, out, _ = run_cli("certify", "--k", 2.29429, 1.16959, 6.86289, 0, "--L", 1.08652, "-m", "ellipsoid",
                           "--form", "gsta", "--no-sim")
    assert code == 1 and "unknown" in out and "--form gsta-curve" in out


def test_x0_with_a_form_that_claims_no_entry_time_prints_why(run_cli):
    # the gsta and region forms claim no entry time; --x0 used to crash the renderer (KeyError 'V0')
    for form in ("gsta", "region"):
        code, out, err = run_cli("certify", "--k", 30, 1, 0.5, 0, "-m", "ellipsoid", "--no-sim", "--form", form,
                                 "--x0", 1, 0, 0, 3, 0, 0)
        assert code == 0 and "internal error" not in err, err
        assert "entry time is only bounded" in out


def test_a_closed_output_pipe_is_not_a_negative_verdict():
    """`gainsynth certify ... | head` whose reader goes away: click answers EPIPE with exit 1, the code
    of "not certified"; gainsynth reports 141 (128 + SIGPIPE) instead.  The read end is closed before
    the command writes anything, so the broken pipe is certain, not a race."""
    import subprocess
    import sys
    p = subprocess.Popen([sys.executable, "-c", "from gainsynth.cli import main; main()", "certify", "--k", "30", "1",
                          "0.5", "0.001", "--no-sim", "--method", "prop1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    _, err = p.communicate(timeout=120)
    assert p.returncode == 141, (p.returncode, err.decode()[-500:])
