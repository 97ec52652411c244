"""End to end: certify -> cross-check, with each bound checked in its own meaning."""
import dataclasses

import pytest

from gainsynth.pipeline import run_methods
from gainsynth.gains import Disturbance, Gains
from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check


@pytest.fixture(scope="module")
def paper_report():
    return run_methods(Gains(30, 1, 0.5, 0.001), Disturbance.with_defaults(), methods="ellipsoid",
                   cross_check=True)


def test_paper_certificate_survives_the_quick_cross_check(paper_report):
    cc = paper_report.cross_check
    assert cc is not None and cc.violations == []
    j = cc.to_json()
    # tightness: certified / worst simulated steady value, both at least 1 (sound) and close
    assert 1.0 <= j["ratio"]["S_norm"] <= 1.25
    assert 1.0 <= j["ratio"]["Z_norm"] <= 1.25
    assert paper_report.passed


def test_shrunk_ultimate_S_bound_is_flagged(paper_report):
    b = paper_report.results["ellipsoid"].certificate.bounds_for_crosscheck()
    assert "S_ultimate" in b                      # the paper case's S bound is the cascade one
    bad = CertifiedBounds(**dict(b, S_ultimate=0.5 * b["S_ultimate"]))
    res = cross_check(Gains(30, 1, 0.5, 0.001), bad, quick=True)
    assert any(v.startswith("S_ultimate") for v in res.violations)


def test_shrunk_Z_bound_is_flagged(paper_report):
    b = paper_report.results["ellipsoid"].certificate.bounds_for_crosscheck()
    bad = CertifiedBounds(**dict(b, Z_norm=0.9 * b["L"]))
    res = cross_check(Gains(30, 1, 0.5, 0.001), bad, quick=True)
    assert any(v.startswith("Z_norm") for v in res.violations)


def test_cli_reports_cross_check_json(run_cli):
    import json
    code, out, _ = run_cli("certify", "--k", 30, 1, 0.5, 0.001, "--json", "-m", "ellipsoid")
    d = json.loads(out)
    cc = d["cross_check"]
    assert code == 0 and cc["violations"] == [] and cc["runs"] > 50
    assert set(cc["worst"]) >= {"S_norm", "Z_norm"} and set(cc["ratio"]) >= {"S_norm", "Z_norm"}
