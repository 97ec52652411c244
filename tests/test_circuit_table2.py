"""The ``paper-table2`` reading, disturbance bounds, figure annotations, light imports."""
from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gainsynth.circuit import (
    DISTURBANCE_PRESETS,
    SinusoidalDisturbance,
    VivianiSurface,
    run_circuit,
)
from gainsynth.circuit.report import compare_with_expected
from gainsynth.gains import PAPER_L, PAPER_L_DOT

ROOT = Path(__file__).resolve().parents[1]
EIGHT = 4


def packaged(name):
    text = resources.files("gainsynth.circuit").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


@pytest.fixture(scope="module")
def table2_result():
    return run_circuit("paper-table2")


def test_paper_table2_puts_every_segment_end_within_a_tenth_of_a_metre(table2_result):
    rows = compare_with_expected(table2_result, 0.1)
    assert len(rows) == 9
    distances = {r["index"]: r["distance"] for r in rows}
    assert all(d <= 0.1 for d in distances.values()), distances
    assert distances[EIGHT + 1] < 0.06  # the eight: 0.205 m as printed, 0.051 m mirrored


def test_paper_table2_differs_from_paper_only_in_the_eights_xz_rotation():
    paper, table2 = packaged("paper"), packaged("paper-table2")
    assert paper["segments"][EIGHT]["xz_rotation"] == "printed"
    assert table2["segments"][EIGHT]["xz_rotation"] == "mirrored"
    for doc in (paper, table2):
        del doc["circuit"]["name"], doc["circuit"]["description"], doc["segments"][EIGHT]["xz_rotation"]
    assert paper == table2
    # the loop centre (1, 0, 6) = (x_r1, y_r1, z_r1 + sqrt(mu_2)) of Section 4 in both
    for name in ("paper", "paper-table2"):
        refs = run_circuit(name, dt=0.01).references
        np.testing.assert_allclose(refs[2], [1.0, 0.0, 6.0])


def test_mirrored_eight_flies_the_xz_circle_the_other_way(table2_result):
    """Independent of the kernel: the sliding motion on the mirrored surface, integrated
    by scipy, circles (x_r4, z_r4 + r_v/2) with angular rate -2 alpha, the printed one with
    +2 alpha; the simulated eight (after reaching) turns like the mirrored one."""
    def xz_rate(surface, e0):
        sol = solve_ivp(lambda t, e: surface.sliding_velocity(e, t), (0.0, 0.5), e0,
                        rtol=1e-10, atol=1e-12, dense_output=True)
        t = np.linspace(0, 0.5, 200)
        e = sol.sol(t)
        theta = np.unwrap(np.arctan2(e[2] - surface.r_v / 2, e[0]))
        return np.polyfit(t, theta, 1)[0]

    printed = VivianiSurface(alpha=-3.0, r_v=1.0)
    mirrored = VivianiSurface(alpha=-3.0, r_v=1.0, xz_rotation="mirrored")
    assert xz_rate(printed, np.zeros(3)) == pytest.approx(2 * -3.0, rel=1e-6)
    assert xz_rate(mirrored, np.zeros(3)) == pytest.approx(-2 * -3.0, rel=1e-6)
    r = table2_result
    seg = r.segments[EIGHT]
    inside = (r.t >= seg.t0 + 0.3) & (r.t < seg.t1 - 0.2)
    e = r.errors[inside]
    theta = np.unwrap(np.arctan2(e[:, 2] - 0.5, e[:, 0]))
    assert np.polyfit(r.t[inside], theta, 1)[0] == pytest.approx(6.0, rel=0.02)


def test_disturbance_bounds_match_the_certificates_paper_values():
    paper = DISTURBANCE_PRESETS["paper"]
    assert isinstance(paper, SinusoidalDisturbance)
    assert paper.bound() == pytest.approx(PAPER_L, rel=1e-15)
    assert paper.rate_bound() == pytest.approx(PAPER_L_DOT, rel=1e-15)
    none = DISTURBANCE_PRESETS["none"]
    assert none.bound() == 0.0 and none.rate_bound() == 0.0


def test_disturbance_bounds_hold_on_a_dense_sampling():
    xi = SinusoidalDisturbance("sine", (0.3, 0.5, 0.2), (1.0, 2.7, 4.1), (0.0, 1.0, 2.0), (0.1, -0.2, 0.0))
    t = np.linspace(0.0, 200.0, 400001)
    values = xi(t)
    rates = np.gradient(values, t, axis=0)
    assert np.linalg.norm(values, axis=1).max() <= xi.bound()
    assert np.linalg.norm(rates, axis=1).max() <= xi.rate_bound() * (1 + 1e-6)
    assert np.linalg.norm(values, axis=1).max() > 0.9 * xi.bound()  # and they are not loose


def test_every_figure_names_gains_and_disturbance_bounds(table2_result):
    from gainsynth.circuit.plots import FIGURES, figure_subtitle

    subtitle = figure_subtitle(table2_result)
    assert "k1..k4 = 30, 1, 0.5, 0.001" in subtitle
    assert f"L = {PAPER_L:.3g} m/s" in subtitle and f"= {PAPER_L_DOT:.3g} m/s" in subtitle
    for name, make in FIGURES.items():
        fig = make(table2_result)
        texts = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
        assert subtitle in texts, name
        assert any(t.startswith(("Position", "Error", "Sliding")) for t in texts), name


def test_figure_subtitle_without_disturbance_has_no_rate_bound():
    from gainsynth.circuit.plots import figure_subtitle

    subtitle = figure_subtitle(run_circuit("paper", disturbance="none", dt=0.01))
    assert "disturbance 'none': L = 0 m/s" in subtitle and "dot L" not in subtitle


def test_3d_segment_end_markers_have_a_legend_entry_and_S_a_unit(table2_result):
    from gainsynth.circuit.plots import plot_3d, plot_sliding

    fig = plot_3d(table2_result)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("segment ends" in label for label in labels)
    sliding = plot_sliding(table2_result)
    assert [ax.get_ylabel() for ax in sliding.axes] == [f"$S_{c}$ (m/s)" for c in "xyz"]


def modules_after(code):
    probe = (f"import sys\n{code}\n"
             "print(','.join(m for m in ('numpy', 'numba', 'matplotlib') if m in sys.modules))")
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=ROOT, timeout=300, check=True).stdout.strip()


def test_light_imports_load_no_numba_numpy_or_matplotlib():
    assert modules_after("import gainsynth.circuit.errors") == ""
    assert modules_after("import gainsynth.cli.simulate\nfrom gainsynth.circuit import CircuitError") == ""
    assert modules_after("from gainsynth.circuit import load_circuit\nload_circuit('paper')") == "numpy"
    flown = modules_after("from gainsynth.circuit import run_circuit\nrun_circuit('paper', dt=0.01)")
    assert flown == "numpy,numba"  # the kernel, but no matplotlib without figures


def test_numba_never_caches_inside_the_package():
    run_circuit("paper", dt=0.01)
    package = ROOT / "gainsynth" / "circuit"
    assert sorted(p.name for p in package.rglob("*.nb[ic]")) == []


def test_divergence_limit_is_far_beyond_the_paper_flight(table2_result):
    """The claim of DIVERGENCE_LIMIT's comment: the circuit stays within 7.1 m and 12 m/s."""
    from gainsynth.circuit.circuit import DIVERGENCE_LIMIT

    assert np.abs(table2_result.positions).max() < 7.1 and np.abs(table2_result.velocities).max() < 12
    assert DIVERGENCE_LIMIT >= 1e4 * 12 and math.isfinite(DIVERGENCE_LIMIT ** 2)
