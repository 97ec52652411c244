"""`gainsynth verify` re-derives every verdict from the evidence: a stored verdict is only a claim.

Each forgery edits a claim and recomputes the digest the way `certfile.digest` does, so only
the re-derivation can catch it.
"""
import json

import pytest

from gainsynth.certfile import digest, verify_certificate


@pytest.fixture(scope="module")
def full_cert(tmp_path_factory):
    """certify --k 30 1 0.5 0.001 (all methods) --save, in-process."""
    from gainsynth.cli.app import main
    path = tmp_path_factory.mktemp("forge") / "c.json"
    with pytest.raises(SystemExit) as exc:
        main(["certify", "--k", "30", "1", "0.5", "0.001", "--no-sim", "--save", str(path), "--json"])
    assert exc.value.code == 0
    return path.read_text()


def _forge(text, tmp_path, edit):
    doc = json.loads(text)
    edit(doc)
    payload = {k: v for k, v in doc.items() if k != "digest"}
    doc["digest"] = digest(payload)
    p = tmp_path / "forged.json"
    p.write_text(json.dumps(doc))
    return p


def test_fresh_full_certificate_verifies(full_cert, tmp_path, run_cli):
    p = tmp_path / "c.json"
    p.write_text(full_cert)
    res = verify_certificate(p)
    assert res.passed and res.consistent, res.problems
    assert {n: m.rederived.value for n, m in res.methods.items()} == {
        "ellipsoid": "certified", "finite-time": "infeasible", "prop1": "infeasible"}
    code, out, _ = run_cli("verify", p)
    assert code == 0 and "certificate valid" in out


def _set(method, verdict):
    def edit(doc):
        doc["methods"][method]["verdict"] = verdict
    return edit


@pytest.mark.parametrize("edit, method, stated, supported", [
    (_set("prop1", "certified"), "prop1", "certified", "infeasible"),
    (_set("finite-time", "certified"), "finite-time", "certified", "infeasible"),
    (_set("ellipsoid", "infeasible"), "ellipsoid", "infeasible", "certified"),
])
def test_forged_verdict_fails_naming_method_and_both_verdicts(full_cert, tmp_path, run_cli,
                                                              edit, method, stated, supported):
    p = _forge(full_cert, tmp_path, edit)
    res = verify_certificate(p)
    assert not res.passed and not res.consistent
    assert any(pr.startswith(f"{method}: the file says {stated}, its evidence supports {supported}")
               for pr in res.problems), res.problems
    code, out, _ = run_cli("verify", p)
    assert code == 1 and "certificate NOT valid" in out and "certificate valid" not in out


def test_forged_required_fails(full_cert, tmp_path, run_cli):
    p = _forge(full_cert, tmp_path, lambda d: d.__setitem__("required", "prop1"))
    res = verify_certificate(p)
    assert not res.passed
    assert any("passed = true" in pr for pr in res.problems), res.problems
    code, out, _ = run_cli("verify", p)
    assert code == 1


def test_forged_required_and_passed_is_consistent_but_not_certified(full_cert, tmp_path, run_cli):
    def edit(doc):
        doc["required"], doc["passed"] = "prop1", False
    p = _forge(full_cert, tmp_path, edit)
    res = verify_certificate(p)
    assert res.consistent and not res.passed
    code, out, _ = run_cli("verify", p)
    assert code == 1 and "prop1 is infeasible: not certified" in out


def test_evidence_removed_rederives_unknown(full_cert, tmp_path):
    def edit(doc):
        doc["methods"]["ellipsoid"]["data"] = None
    res = verify_certificate(_forge(full_cert, tmp_path, edit))
    assert res.methods["ellipsoid"].rederived.value == "unknown" and not res.passed


def test_evidence_moved_between_methods_is_not_believed(full_cert, tmp_path):
    def edit(doc):
        doc["methods"]["finite-time"]["data"] = doc["methods"]["prop1"]["data"]
    res = verify_certificate(_forge(full_cert, tmp_path, edit))
    assert res.methods["finite-time"].rederived.value == "unknown"
    assert not res.consistent


def test_unknown_method_in_file_fails(full_cert, tmp_path):
    def edit(doc):
        doc["methods"]["lyapunov"] = {"verdict": "certified", "data": {}}
    res = verify_certificate(_forge(full_cert, tmp_path, edit))
    assert not res.passed and any("unknown method 'lyapunov'" in pr for pr in res.problems)


def test_non_utf8_and_directory_are_bad_input(tmp_path, run_cli):
    p = tmp_path / "bin.json"
    p.write_bytes(b"\xff\xfe\x00garbage")
    code, _, err = run_cli("verify", p)
    assert code == 2 and "UTF-8" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli("verify", tmp_path)
    assert code == 2 and "is a directory" in err
