"""PNG figures of a circuit run in the layout of the paper's Figures 10-16.

Colours follow the paper's text on Figure 10 (x yellow, y violet, z red:
"straight line parallel to the Y axis ... the yellow and red curves remain
constant").  Segment boundaries are drawn as dotted vertical lines and
numbered as in Table 2.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.transforms import blended_transform_factory  # noqa: E402

__all__ = ["AXIS_COLOURS", "FIGURES", "plot_all", "plot_position", "plot_error", "plot_xy",
           "plot_xz", "plot_3d", "plot_controls", "plot_sliding"]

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
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    idx = _plot_indices(result)
    for c in range(3):
        ax.plot(result.t[idx], values[idx, c], color=AXIS_COLOURS[c], lw=1.6, label=names[c])
    _time_axes(ax, result)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=11, pad=14)
    span = np.ptp(values)
    ax.set_ylim(values.min() - 0.06 * span, values.max() + 0.06 * span)
    _segment_guides(ax, result)
    ax.legend(loc="lower left", fontsize=9, framealpha=0.9)
    fig.tight_layout()
    return fig


def plot_position(result):
    """Figure 10: position x, y, z versus time."""
    return _three_curves(result, result.positions, "Position (m)", ("x", "y", "z"),
                         "Position (cf. Figure 10)")


def plot_error(result):
    """Figure 11: position error with respect to each segment's reference point."""
    return _three_curves(result, result.errors, "Error (m)", ("$e_x$", "$e_y$", "$e_z$"),
                         "Error (cf. Figure 11)")


def _plane(result, i, j, names, title):
    fig, ax = plt.subplots(figsize=(6.0, 5.2))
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
    ax.set_title(title, fontsize=11)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def plot_xy(result):
    """Figure 12: path projected on the XY plane."""
    return _plane(result, 0, 1, ("X", "Y"), "Position evolution (2D): XY plane (cf. Figure 12)")


def plot_xz(result):
    """Figure 13: path projected on the XZ plane."""
    return _plane(result, 0, 2, ("X", "Z"), "Position evolution (2D): XZ plane (cf. Figure 13)")


def plot_3d(result, *, elev=25.0, azim=-60.0, title="Position evolution (3D) (cf. Figure 14)"):
    """Figures 14-15: 3D path seen from ``(elev, azim)``."""
    fig = plt.figure(figsize=(6.8, 5.6))
    ax = fig.add_subplot(projection="3d")
    p = result.positions
    idx = _plot_indices(result)
    ax.plot(p[idx, 0], p[idx, 1], p[idx, 2], color=_PATH_COLOUR, lw=1.3)
    ax.scatter(*p[0], color="k", s=18, depthshade=False)
    ends = np.array([s.end for s in result.segments])
    ax.scatter(ends[:, 0], ends[:, 1], ends[:, 2], color="#A2142F", s=10, depthshade=False)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z (m)")
    spans = np.ptp(p, axis=0)
    ax.set_box_aspect(np.maximum(spans, 0.2 * spans.max()))
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(title, fontsize=11)
    fig.tight_layout()
    return fig


def _stacked(result, values, names, ylabel_fmt, title, *, clip_quantile=None):
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.4), sharex=True)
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
    axes[0].set_title(title, fontsize=11, pad=14)
    fig.tight_layout()
    return fig


def plot_controls(result):
    """Figure 16: applied control signals ``u_bar`` of (73)."""
    return _stacked(result, result.controls, ("x", "y", "z"), "$u_{}$ (m/s$^2$)",
                    "Sliding mode control signals (cf. Figure 16)")


def plot_sliding(result):
    """Sliding variables ``S`` of the active surface (not a figure of the paper)."""
    return _stacked(result, result.sliding, ("x", "y", "z"), "$S_{}$",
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


def plot_all(result, out_dir):
    """Write every figure of :data:`FIGURES` into ``out_dir``.

    Parameters
    ----------
    result : CircuitResult
        A finished run.
    out_dir : path
        Existing or new directory.

    Returns
    -------
    dict of str to Path
        File name to written path.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, make in FIGURES.items():
        fig = make(result)
        path = out_dir / name
        fig.savefig(path, dpi=_DPI)
        plt.close(fig)
        written[name] = path
    return written
