"""Certificate files: save, re-check without a solver, reject tampering."""
import json

import pytest


def _save(run_cli, tmp_path, *extra):
    path = tmp_path / "cert.json"
    code, out, err = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "--no-sim", "--save", path, *extra)
    assert path.exists(), err
    return path


def test_fresh_prop1_certificate_is_consistent_but_certifies_nothing(run_cli, tmp_path):
    path = _save(run_cli, tmp_path, "-m", "prop1")
    code, out, err = run_cli("verify", path)
    assert code == 1 and "certificate consistent" in out and "prop1 is infeasible" in out
    assert "evidence gives infeasible" in out and "DOES NOT FOLLOW" not in out


def test_tampered_certificate_fails(run_cli, tmp_path):
    path = _save(run_cli, tmp_path, "-m", "prop1")
    doc = json.loads(path.read_text())
    doc["methods"]["prop1"]["data"]["v"][1] = "-1/31"
    path.write_text(json.dumps(doc))
    code, out, _ = run_cli("verify", path)
    assert code == 1 and "A1 v != 0" in out and "digest mismatch" in out


def test_edit_that_keeps_math_valid_is_still_caught_by_the_digest(run_cli, tmp_path):
    path = _save(run_cli, tmp_path, "-m", "prop1")
    doc = json.loads(path.read_text())
    doc["methods"]["prop1"]["data"]["v"] = [str(2 * __import__("fractions").Fraction(x))
                                            for x in doc["methods"]["prop1"]["data"]["v"]]
    path.write_text(json.dumps(doc))
    code, out, _ = run_cli("verify", path)
    assert code == 1 and "digest mismatch" in out and "DOES NOT FOLLOW" not in out


@pytest.mark.parametrize("content, needle", [
    ("{not json", "not valid JSON"),
    ('{"format": "other"}', "not a gainsynth certificate"),
    ('{"format": "gainsynth-certificate/1"}', "missing field"),
])
def test_malformed_certificate_is_bad_input(run_cli, tmp_path, content, needle):
    p = tmp_path / "c.json"
    p.write_text(content)
    code, out, err = run_cli("verify", p)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_missing_file_and_unwritable_save(run_cli, tmp_path):
    code, _, err = run_cli("verify", tmp_path / "nope.json")
    assert code == 2 and "does not exist" in err
    code, _, err = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "-m", "prop1", "--no-sim",
                           "--save", tmp_path / "no" / "dir" / "c.json")
    assert code == 2 and "does not exist" in err


def _tamper_first_P_entry(path, method):
    from fractions import Fraction
    doc = json.loads(path.read_text())
    P = doc["methods"][method]["data"]["P"]
    P[0][0] = str(Fraction(P[0][0]) / 3)
    path.write_text(json.dumps(doc))


def test_finite_time_certificate_round_trip_and_tamper(run_cli, tmp_path):
    path = tmp_path / "ft.json"
    code, _, err = run_cli("certify", "--k", 3, 1, 2, 0.5, "--L", 0.3, "--L-dot", 1, "-m", "finite-time",
                           "--no-sim", "--save", path)
    assert code == 0, err
    code, out, _ = run_cli("verify", path)
    assert code == 0 and "re-checked exactly" in out
    _tamper_first_P_entry(path, "finite-time")
    code, out, _ = run_cli("verify", path)
    assert code == 1 and "exact LDL^T fails" in out


def test_finite_time_infeasibility_is_rechecked(run_cli, tmp_path):
    path = _save(run_cli, tmp_path, "-m", "finite-time")
    code, out, _ = run_cli("verify", path)
    assert code == 1 and "finite-time convergence is impossible" in out and "certificate consistent" in out


@pytest.fixture(scope="module")
def ellipsoid_cert(tmp_path_factory):
    from gainsynth.certfile import save_certificate
    from gainsynth.pipeline import run_methods
    from gainsynth.gains import DisturbanceBound, Gains
    path = tmp_path_factory.mktemp("cert") / "ellipsoid.json"
    save_certificate(run_methods(Gains(30, 1, 0.5, 0.001), DisturbanceBound.with_defaults(), methods="ellipsoid"), path)
    return path.read_text()


def test_fresh_ellipsoid_certificate_verifies_without_a_solver(tmp_path, ellipsoid_cert):
    import subprocess
    import sys
    p = tmp_path / "c.json"
    p.write_text(ellipsoid_cert)
    code = ("import sys, builtins\n"
            "real = builtins.__import__\n"
            "def guard(name, *a, **k):\n"
            "    if name.split('.')[0] in ('cvxpy', 'clarabel', 'scs'):\n"
            "        raise ImportError('solver imported during verify: ' + name)\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = guard\n"
            "from gainsynth.certfile import verify_certificate\n"
            f"r = verify_certificate({str(p)!r}); print(r.passed, r.problems)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("True"), out.stdout


@pytest.mark.parametrize("edit, needle", [
    ("P", "LDL^T"),
    ("claimed", "tighter than the checked certificate gives"),
    ("L", "evidence gives unknown"),      # L is re-derived from the file's disturbance: the blocks fail
])
def test_tampered_ellipsoid_certificate_fails(run_cli, tmp_path, ellipsoid_cert, edit, needle):
    from fractions import Fraction
    doc = json.loads(ellipsoid_cert)
    data = doc["methods"]["ellipsoid"]["data"]
    if edit == "P":
        P = data["exact"]["P"]
        P[2][2] = {"q": str(Fraction(P[2][2]["q"]) / 10)}
    elif edit == "claimed":
        data["claimed"]["S_norm"] *= 0.5
    else:
        doc["disturbance"]["L"] *= 1.5
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc))
    code, out, _ = run_cli("verify", p)
    assert code == 1 and needle in out
