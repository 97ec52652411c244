"""PNG figures of a circuit run in the layout of the paper's Figures 10-16.

Colours follow the paper's text on Figure 10 (x yellow, y violet, z red:
"straight line parallel to the Y axis ... the yellow and red curves remain
constant").  Segment boundaries are drawn as dotted vertical lines and
numbered as in Table 2.  Every figure carries a subtitle with the circuit, the
gains, the disturbance bounds ``L`` (and ``L_dot``) and the step.

This module imports matplotlib (slow): :mod:`gainsynth.circuit.report` imports it
only when figures are written.  Figures are built with matplotlib's object API
(no pyplot, so no global figure state) and rendered to PNG bytes, which the caller
writes atomically.
"""
from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

__all__ = ["AXIS_COLOURS", "FIGURES", "figure_subtitle", "render_png", "render_all", "plot_position",
           "plot_error", "plot_xy", "plot_xz", "plot_3d", "plot_controls", "plot_sliding"]

#: MATLAB-like colours used for the x, y and z curves.
AXIS_COLOURS = ("#EDB120", "#7E2F8E", "#D95319")
_PATH_COLOUR = "#0072BD"
_DPI = 150


#: Upper bound on the number of samples drawn per curve (rendering cost).
MAX_PLOTTED_SAMPLES = 4000


def _plot_indices(result):
    """Evenly strided sample indices plus every segment boundary (keeps the switching spikes)."""
    n = result.t.size
    stride = max(1, -(-n // MAX_PLOTTED_SAMPLES))
    starts = np.flatnonzero(np.diff(result.segment_index)) + 1
    keep = np.concatenate([np.arange(0, n, stride), starts, np.minimum(starts + 1, n - 1),
                           np.maximum(starts - 1, 0), [n - 1]])
    return np.unique(keep)


def _g(value):
    return f"{value:.3g}"


def figure_subtitle(result):
    """One line naming what was flown: circuit, gains, disturbance bounds ``L`` (``L_dot``), step.

    ``L`` bounds ``||xi||`` and ``L_dot`` bounds ``||d xi/dt||``
    (:meth:`~gainsynth.circuit.spec.SinusoidalDisturbance.bound`); ``L_dot`` is
    shown when the disturbance varies in time.
    """
    opts = result.options
    dist = opts.disturbance
    L, L_dot = dist.bound(), dist.rate_bound()
    text = (f"{result.circuit.name}: k1..k4 = {', '.join(_g(k) for k in opts.gains)};  "
            f"disturbance '{dist.name or dist.kind}': L = {_g(L)} m/s$^2$")
    if L_dot > 0:
        text += f", $\\dot L$ = {_g(L_dot)} m/s$^3$"
    dt = opts.dt
    return text + f";  dt = {_g(dt * 1e3)} ms" if dt < 0.1 else text + f";  dt = {_g(dt)} s"


def _titles(fig, ax, result, title):
    """Figure title on top, the run's subtitle (gains, L, dt) just above the axes."""
    fig.suptitle(title, fontsize=11)
    ax.set_title(figure_subtitle(result), fontsize=8, color="0.25", pad=14)


def _segment_guides(ax, result, *, labels=True):
    for seg in result.segments[1:]:
        ax.axvline(seg.t0, color="0.6", lw=0.6, ls=":", zorder=0)
    if labels:  # segment numbers of Table 2 just above the axes
        trans = blended_transform_factory(ax.transData, ax.transAxes)
        for seg in result.segments:
            ax.text(0.5 * (seg.t0 + seg.t1), 1.01, str(seg.index + 1), transform=trans,
                    ha="center", va="bottom", fontsize=7, color="0.45")


def _time_axes(ax, result):
    ax.set_xlim(result.t[0], result.t[-1])
    ax.grid(True, color="0.88", lw=0.6)
    ax.set_xlabel("Time (s)")


def _three_curves(result, values, ylabel, names, title):
    fig = Figure(figsize=(7.0, 4.4), layout="constrained")
    ax = fig.add_subplot()
    idx = _plot_indices(result)
    for c in range(3):
        ax.plot(result.t[idx], values[idx, c], color=AXIS_COLOURS[c], lw=1.6, label=names[c])
    _time_axes(ax, result)
    ax.set_ylabel(ylabel)
    _titles(fig, ax, result, title)
    span = np.ptp(values)
    ax.set_ylim(values.min() - 0.06 * span, values.max() + 0.06 * span)
    _segment_guides(ax, result)
    ax.legend(loc="lower left", fontsize=9, framealpha=0.9)
    return fig


def plot_position(result):
    """Figure 10: position x, y, z versus time."""
    return _three_curves(result, result.positions, "Position (m)", ("x", "y", "z"),
                         "Position (cf. Figure 10)")


def plot_error(result):
    """Figure 11: position error with respect to each segment's reference point."""
    return _three_curves(result, result.errors, "Error (m)", ("$e_x$", "$e_y$", "$e_z$"),
                         "Error (cf. Figure 11)")


def _plane(result, i, j, names, title, legend_loc):
    fig = Figure(figsize=(6.4, 5.4), layout="constrained")
    ax = fig.add_subplot()
    p = result.positions
    idx = _plot_indices(result)
    ax.plot(p[idx, i], p[idx, j], color=_PATH_COLOUR, lw=1.4)
    ax.plot(p[0, i], p[0, j], "o", color="k", ms=5, label="start / end")
    refs = result.references
    ax.plot(refs[:, i], refs[:, j], "x", color="#A2142F", ms=6, mew=1.5, label="reference points")
    ax.set_xlabel(f"{names[0]} (m)")
    ax.set_ylabel(f"{names[1]} (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, color="0.88", lw=0.6)
    fig.suptitle(title, fontsize=11)
    ax.set_title(figure_subtitle(result), fontsize=8, color="0.25")
    ax.legend(loc=legend_loc, fontsize=8, framealpha=0.9)
    return fig


def plot_xy(result):
    """Figure 12: path projected on the XY plane."""
    return _plane(result, 0, 1, ("X", "Y"), "Position evolution (2D): XY plane (cf. Figure 12)",
                  "lower right")


def plot_xz(result):
    """Figure 13: path projected on the XZ plane."""
    return _plane(result, 0, 2, ("X", "Z"), "Position evolution (2D): XZ plane (cf. Figure 13)",
                  "upper right")


def plot_3d(result, *, elev=25.0, azim=-60.0, title="Position evolution (3D) (cf. Figure 14)"):
    """Figures 14-15: 3D path seen from ``(elev, azim)``."""
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    p = result.positions
    idx = _plot_indices(result)
    ax.plot(p[idx, 0], p[idx, 1], p[idx, 2], color=_PATH_COLOUR, lw=1.3, label="path")
    ax.scatter(*p[0], color="k", s=18, depthshade=False, label="start / end")
    ends = np.array([s.end for s in result.segments])
    ax.scatter(ends[:, 0], ends[:, 1], ends[:, 2], color="#A2142F", s=12, depthshade=False,
               label="segment ends (Table 2 rows)")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z (m)")
    spans = np.ptp(p, axis=0)
    ax.set_box_aspect(np.maximum(spans, 0.2 * spans.max()), zoom=0.88)  # room for the axis labels
    ax.view_init(elev=elev, azim=azim)
    fig.suptitle(title, fontsize=11)
    ax.set_title(figure_subtitle(result), fontsize=8, color="0.25")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return fig


def _stacked(result, values, names, ylabel_fmt, title, *, clip_quantile=None):
    fig = Figure(figsize=(7.0, 6.6), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    idx = _plot_indices(result)
    for c, ax in enumerate(axes):
        ax.plot(result.t[idx], values[idx, c], color=AXIS_COLOURS[c], lw=1.1)
        ax.set_ylabel(ylabel_fmt.format(names[c]))
        ax.grid(True, color="0.88", lw=0.6)
        ax.set_xlim(result.t[0], result.t[-1])
        if clip_quantile is not None:
            lim = np.quantile(np.abs(values[:, c]), clip_quantile)
            peak = np.abs(values[:, c]).max()
            if peak > 1.5 * lim > 0:
                ax.set_ylim(-1.5 * lim, 1.5 * lim)
                ax.text(0.995, 0.04, f"clipped; peak |value| = {peak:.3g}",
                        transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.35",
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1})
        _segment_guides(ax, result, labels=(c == 0))
    axes[-1].set_xlabel("Time (s)")
    _titles(fig, axes[0], result, title)
    return fig


def plot_controls(result):
    """Figure 16: applied control signals ``u_bar`` of (73)."""
    return _stacked(result, result.controls, ("x", "y", "z"), "$u_{}$ (m/s$^2$)",
                    "Sliding mode control signals (cf. Figure 16)")


def plot_sliding(result):
    """Sliding variables ``S`` of the active surface (not a figure of the paper)."""
    return _stacked(result, result.sliding, ("x", "y", "z"), "$S_{}$ (m/s)",
                    "Sliding variables of the active surface", clip_quantile=0.98)


#: File name and plotting function of every figure written by :func:`plot_all`.
FIGURES = {
    "fig10_position.png": plot_position,
    "fig11_error.png": plot_error,
    "fig12_xy.png": plot_xy,
    "fig13_xz.png": plot_xz,
    "fig14_3d.png": lambda r: plot_3d(r),
    "fig15_3d.png": lambda r: plot_3d(r, elev=12.0, azim=-140.0,
                                      title="Position evolution (3D) (cf. Figure 15)"),
    "fig16_control.png": plot_controls,
    "sliding_variables.png": plot_sliding,
}


def render_png(fig):
    """PNG bytes of ``fig`` at the figures' resolution."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_DPI)
    return buffer.getvalue()


def render_all(result):
    """Yield ``(file name, PNG bytes)`` for every figure of :data:`FIGURES`, one at a time.

    Parameters
    ----------
    result : CircuitResult
        A finished run.
    """
    for name, make in FIGURES.items():
        yield name, render_png(make(result))
