"""Heatmap annotations only where they fit; every figure names the fixed gains and L, L-dot."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_sweep import FAKE

from gainsynth import pipeline as cert_mod
from gainsynth.report import Grid, bounds_figure, line_figures, load_sweep, region_figure
from gainsynth.sweep import GridSpec, run_sweep


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setitem(cert_mod.FAMILIES, "fake", FAKE)


def grid_of(tmp_path, ranges) -> Grid:
    spec = GridSpec.build(ranges, "fake")
    run_sweep(spec, tmp_path / "o", executor="inline", progress=False)
    return Grid(*load_sweep(tmp_path / "o"))


def cell_texts(fig):
    """(text artist, its window extent) of every number written inside a heatmap cell."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    return [(t, t.get_window_extent(renderer)) for ax in fig.axes for t in ax.texts]


def overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_small_grid_cells_are_annotated_inside_their_cells(tmp_path, fake):
    grid = grid_of(tmp_path, {"k1": "5:30:4", "k3": "0.5:5:3"})
    fig = bounds_figure(grid, "fake", (0, 1), {})
    texts = cell_texts(fig)
    n_finite = sum(int(np.isfinite(grid.numbers("fake", f)).sum()) for f in ("S_norm", "Z_norm"))
    assert n_finite > 0 and len(texts) == n_finite
    for (_, a), (_, b) in itertools.combinations(texts, 2):
        assert not overlaps(a, b)


def test_dense_grid_numbers_never_overlap(tmp_path, fake):
    """10 x 8 cells: the numbers do not fit, so none are written (the colour bar gives the values)."""
    grid = grid_of(tmp_path, {"k1": "5:50:10", "k3": "0.1:10:log8"})
    fig = bounds_figure(grid, "fake", (0, 1), {})
    texts = cell_texts(fig)
    for (_, a), (_, b) in itertools.combinations(texts, 2):
        assert not overlaps(a, b), "numbers in neighbouring cells overlap"
    assert texts == []
    assert len(fig.axes) == 4                       # two heatmaps, each with its colour bar


def test_every_figure_names_the_fixed_gains_and_disturbance(tmp_path, fake):
    grid = grid_of(tmp_path, {"k1": "5:30:4", "k3": "0.5:5:3"})
    figs = [region_figure(grid, (0, 1), {}), bounds_figure(grid, "fake", (0, 1), {})]
    for fig in figs:
        sub = fig.get_suptitle()
        assert "$k_2$ = 1" in sub and "$k_4$ = 0.001" in sub
        assert "$L$ = 0.6062" in sub and r"$\dot{L}$ = 2.122" in sub
        assert "$k_1$ =" not in sub and "$k_3$ =" not in sub     # swept: on the axes, not fixed
    line = grid_of(tmp_path / "one", {"k1": "5:30:4"})
    for _, fig in line_figures(line, {}, ["fake"]):
        assert "$k_3$ = 0.5" in fig.get_suptitle() and r"$\dot{L}$" in fig.get_suptitle()
