"""Report of a sweep directory: heatmaps, best gain sets, verdict summary, CSV.

:func:`build_report` reads ``OUT/sweep.json`` and ``OUT/results.jsonl`` (a
torn last line is ignored, nothing is modified) and writes

``report.html``
    self-contained (figures embedded as base64 PNG, inline CSS);
``report.md``
    the same content, with the PNGs next to it in ``OUT/``;
``results.csv``
    one row per computed point: its gains, disturbance and every method's
    re-derived verdict, stored (claimed) verdict and key numbers;
``region_<a>_<b>.png`` / ``bounds_<a>_<b>.png``
    for every pair of swept quantities: the verdict of every method, and the
    certified ||S|| and ||Z|| bounds (for methods that report them).

With more than two swept quantities each heatmap is a *projection*: a cell
shows the best outcome over the quantities not on its axes (certified if
some value of them certifies; the smallest certified bound), unless
``slice_at`` fixes those quantities, in which case the grid value nearest to
the requested one is used.  Every figure says which, and names the fixed
gains and disturbance bounds in its subtitle.

Evidence decides, never a label: every verdict shown is re-derived from the
row's stored certificate data by :func:`gainsynth.sweep.evidence.row_verdicts`;
a row whose stored verdict its evidence does not support is drawn and listed
as *contradicted* (a failure), never believed.
"""
from __future__ import annotations

import base64
import csv
import html
import io
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.sweep import DIMENSIONS, GAIN_NAMES, RESULTS_FILE, SPEC_FILE, Axis, GridSpec, load_results
from gainsynth.sweep.evidence import RowVerdict, row_passed, row_verdicts
from gainsynth.sweep.store import publish

__all__ = ["BOUND_FIELDS", "VERDICT_STYLE", "Grid", "ReportFiles", "best_gain_sets", "bound_methods",
           "bounds_figure", "build_report", "contradictions", "line_figures", "load_sweep", "parse_slice",
           "region_figure", "verdict_summary", "write_csv"]

#: Verdict -> (code, colour, label).  Codes order "best":
#: certified > unknown > error > contradicted > infeasible.
VERDICT_STYLE = {
    "missing": (0, "#f0f0f0", "not computed"),
    "infeasible": (1, "#d7301f", "infeasible"),
    "contradicted": (2, "#111111", "contradicted by its evidence"),
    "error": (3, "#6a51a3", "error"),
    "unknown": (4, "#fdbb2d", "unknown"),
    "certified": (5, "#1a9850", "certified"),
}
_CODE_TO_VERDICT = {v[0]: k for k, v in VERDICT_STYLE.items()}
#: Bound fields drawn as heatmaps, with their labels.
BOUND_FIELDS = (("S_norm", "certified bound on ‖S‖"), ("Z_norm", "certified bound on ‖Z‖"))
LABELS = {"k1": "k₁", "k2": "k₂", "k3": "k₃", "k4": "k₄", "L": "L (‖ξ‖ ≤ L)", "L_dot": "L̇ (‖ξ̇‖ ≤ L̇)"}
#: Tick labels for every grid value when an axis has at most this many values.
_ANNOTATE_MAX = 12
#: Font sizes (pt) tried for the numbers inside heatmap cells, largest first.
_CELL_FONTS = (8.0, 7.0, 6.0)
#: In-memory key of a record's re-derived verdicts (never written).
_CHECKED = "_rederived"


@dataclass
class ReportFiles:
    """Paths written by :func:`build_report`."""

    html: Path
    markdown: Path
    csv: Path
    figures: list[Path] = field(default_factory=list)
    n_records: int = 0
    n_points: int = 0
    projection: str = ""
    #: (key, method, stored verdict, re-derived verdict, detail) of every contradicted verdict
    contradicted: list[tuple[str, str, str, str, str]] = field(default_factory=list)
    #: rows whose required method's evidence proves certified
    passed: int = 0


# ----------------------------------------------------------------------------- loading
def load_sweep(out: Path) -> tuple[GridSpec, list[dict]]:
    """Spec and records (sorted by index) of sweep directory ``out``.

    Raises
    ------
    BadInputError
        ``out`` is not a sweep directory, or its files are inconsistent.
    """
    out = Path(out)
    spec_path = out / SPEC_FILE
    if not out.is_dir():
        raise BadInputError(f"{out} is not a directory")
    if not spec_path.exists():
        raise BadInputError(f"{out} is not a sweep directory: {SPEC_FILE} is missing")
    try:
        spec = GridSpec.from_json(json.loads(spec_path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise BadInputError(f"cannot read {spec_path}: {exc}") from None
    loaded = load_results(out / RESULTS_FILE, spec)
    return spec, [loaded.records[i] for i in sorted(loaded.records)]


def _method_key(m: str) -> str:
    return m.replace("-", "_")


def checked(rec: dict) -> dict[str, RowVerdict]:
    """The record's verdicts re-derived from its evidence (computed once, kept in memory)."""
    c = rec.get(_CHECKED)
    if c is None:
        c = rec[_CHECKED] = row_verdicts(rec)
    return c


def _verdict(rec: dict, method: str) -> str:
    """The verdict shown for ``method``: re-derived from evidence, or ``contradicted``."""
    v = checked(rec).get(_method_key(method))
    return "missing" if v is None else v.shown


def contradictions(records: Sequence[dict]) -> list[tuple[dict, RowVerdict]]:
    """Every (record, method verdict) whose stored verdict its evidence does not support."""
    return [(r, v) for r in records for v in checked(r).values() if v.contradicted]


def _number(rec: dict, method: str, name: str) -> float:
    v = rec.get("methods", {}).get(_method_key(method), {}).get(name)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def bound_methods(spec: GridSpec, records: Sequence[dict]) -> list[str]:
    """Methods that reported an ||S|| or ||Z|| bound on at least one certified point."""
    out = []
    for m in spec.methods:
        if any(_verdict(r, m) == "certified" and any(math.isfinite(_number(r, m, f)) for f, _ in BOUND_FIELDS)
               for r in records):
            out.append(m)
    return out


# ----------------------------------------------------------------------------- grids
def _nearest_index(axis: Axis, value: float) -> int:
    vals = np.asarray(axis.values)
    if axis.log_scale and value > 0:
        return int(np.argmin(np.abs(np.log(vals) - math.log(value))))
    return int(np.argmin(np.abs(vals - value)))


def parse_slice(spec: GridSpec, items: Sequence[str] | dict | None) -> dict[str, float]:
    """``["k2=1", "L=0.5"]`` -> ``{"k2": 1.0, "L": 0.5}``, validated against the swept quantities."""
    if not items:
        return {}
    pairs = items.items() if isinstance(items, dict) else [_split_eq(s) for s in items]
    out = {}
    swept = [a.name for a in spec.swept]
    for name, value in pairs:
        if name not in swept:
            raise BadInputError(f"--slice {name}: not a swept quantity (swept: {', '.join(swept) or 'none'})")
        try:
            out[name] = float(value)
        except (TypeError, ValueError):
            raise BadInputError(f"--slice {name}={value!r}: not a number") from None
    return out


def _split_eq(s: str) -> tuple[str, str]:
    if "=" not in s:
        raise BadInputError(f"--slice {s!r}: expected NAME=VALUE")
    k, v = s.split("=", 1)
    return k.strip(), v.strip()


class Grid:
    """The records of a sweep arranged on the swept axes (an n-d array of indices)."""

    def __init__(self, spec: GridSpec, records: Sequence[dict]) -> None:
        self.spec = spec
        self.axes = list(spec.swept)
        shape = tuple(len(a.values) for a in self.axes)
        self.record_at = np.full(shape if shape else (1,), -1, dtype=int)
        self.records = list(records)
        pos = {a.name: {repr(v): i for i, v in enumerate(a.values)} for a in self.axes}
        for r_i, rec in enumerate(self.records):
            vals = {**rec["gains"], **rec["disturbance"]}
            idx = tuple(pos[a.name][repr(float(vals[a.name]))] for a in self.axes)
            self.record_at[idx if idx else (0,)] = r_i

    def verdict_codes(self, method: str) -> np.ndarray:
        codes = np.zeros(self.record_at.shape, dtype=int)
        for idx, r_i in np.ndenumerate(self.record_at):
            if r_i >= 0:
                codes[idx] = VERDICT_STYLE.get(_verdict(self.records[r_i], method), VERDICT_STYLE["error"])[0]
        return codes

    def numbers(self, method: str, name: str, certified_only: bool = True) -> np.ndarray:
        vals = np.full(self.record_at.shape, np.nan)
        for idx, r_i in np.ndenumerate(self.record_at):
            if r_i >= 0:
                rec = self.records[r_i]
                if not certified_only or _verdict(rec, method) == "certified":
                    vals[idx] = _number(rec, method, name)
        return vals

    def project(self, arr: np.ndarray, keep: tuple[int, int] | tuple[int], slice_at: dict[str, float],
                best: str) -> np.ndarray:
        """Reduce ``arr`` to the axes ``keep``: fix sliced axes, take the best over the rest.

        ``best`` is ``"max"`` (verdict codes) or ``"min"`` (bounds, NaN-aware).
        """
        index: list[Any] = []
        for i, a in enumerate(self.axes):
            if i in keep:
                index.append(slice(None))
            elif a.name in slice_at:
                index.append(_nearest_index(a, slice_at[a.name]))
            else:
                index.append(slice(None))
        sub = arr[tuple(index)]
        # axes of ``sub``: the kept ones and the un-sliced others, in original order
        remaining = [i for i, a in enumerate(self.axes) if i in keep or a.name not in slice_at]
        reduce_axes = tuple(j for j, i in enumerate(remaining) if i not in keep)
        if reduce_axes:
            if best == "max":
                sub = sub.max(axis=reduce_axes)
            else:
                with np.errstate(all="ignore"):
                    allnan = np.all(np.isnan(sub), axis=reduce_axes)
                    sub = np.where(allnan, np.nan, np.nanmin(np.where(np.isnan(sub), np.inf, sub), axis=reduce_axes))
        kept_order = [i for i in remaining if i in keep]
        if len(kept_order) == 2 and kept_order != list(keep):
            sub = sub.T
        return sub

    def projection_text(self, keep: Sequence[int], slice_at: dict[str, float], how: str = "best verdict") -> str:
        """Human sentence: what happened to the axes not in ``keep`` (``how``: what is taken over them)."""
        parts = []
        for i, a in enumerate(self.axes):
            if i in keep:
                continue
            if a.name in slice_at:
                v = a.values[_nearest_index(a, slice_at[a.name])]
                parts.append(f"slice {a.name} = {v:.4g}")
            else:
                parts.append(f"{how} over {a.name} ∈ [{a.values[0]:.4g}, {a.values[-1]:.4g}] ({len(a.values)} values)")
        return "; ".join(parts)


# ----------------------------------------------------------------------------- figures
def _edges(axis: Axis) -> np.ndarray:
    v = np.asarray(axis.values, dtype=float)
    if axis.log_scale:
        lv = np.log(v)
        mid = (lv[:-1] + lv[1:]) / 2
        e = np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]])
        return np.exp(e)
    mid = (v[:-1] + v[1:]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _setup_axes(ax, xa: Axis, ya: Axis) -> None:
    if xa.log_scale:
        ax.set_xscale("log")
    if ya.log_scale:
        ax.set_yscale("log")
    ax.set_xlabel(LABELS.get(xa.name, xa.name) + (" (log)" if xa.log_scale else ""))
    ax.set_ylabel(LABELS.get(ya.name, ya.name) + (" (log)" if ya.log_scale else ""))
    ex, ey = _edges(xa), _edges(ya)
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    if len(xa.values) <= _ANNOTATE_MAX:
        ax.set_xticks(xa.values)
        ax.set_xticklabels([f"{v:.3g}" for v in xa.values], rotation=45, ha="right", fontsize=8)
        ax.minorticks_off() if not (xa.log_scale or ya.log_scale) else None
    if len(ya.values) <= _ANNOTATE_MAX:
        ax.set_yticks(ya.values)
        ax.set_yticklabels([f"{v:.3g}" for v in ya.values], fontsize=8)
    if xa.log_scale:
        ax.xaxis.set_minor_locator(_null_locator())
    if ya.log_scale:
        ax.yaxis.set_minor_locator(_null_locator())


def _null_locator():
    from matplotlib.ticker import NullLocator
    return NullLocator()


def _figure(ncols: int, height: float = 4.2):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(max(4.8, 4.6 * ncols), height), dpi=110, layout="constrained")
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, axes


#: Mathtext names of the quantities, for figure subtitles.
_MATH = {"k1": "$k_1$", "k2": "$k_2$", "k3": "$k_3$", "k4": "$k_4$", "L": "$L$", "L_dot": r"$\dot{L}$"}


def fixed_text(spec: GridSpec) -> str:
    """``fixed: k2 = 1, k4 = 0.001, L = 0.606, L̇ = 2.12`` (mathtext) for a figure subtitle."""
    parts = [f"{_MATH[a.name]} = {a.values[0]:.4g}" for a in spec.axes if not a.swept]
    return ("fixed: " + ", ".join(parts)) if parts else "nothing fixed"


def _suptitle(fig, title: str, spec: GridSpec, proj: str = "") -> None:
    lines = [title, fixed_text(spec)] + ([f"({proj})"] if proj else [])
    fig.suptitle("\n".join(lines), fontsize=11)


def annotate_cells(fig, ax, xa: Axis, ya: Axis, vals: np.ndarray, norm) -> float | None:
    """Write each finite value of ``vals`` inside its cell, only where the numbers fit.

    The largest font of :data:`_CELL_FONTS` whose longest label fits the
    smallest cell (as drawn, after layout) is used; when none fits, nothing is
    written and the colour bar alone gives the values.

    Returns
    -------
    float or None
        The font size used, or None when the numbers do not fit.
    """
    labels = {(i, j): f"{v:.3g}" for (i, j), v in np.ndenumerate(vals) if np.isfinite(v)}
    if not labels:
        return None
    fig.draw_without_rendering()                  # final layout: the cells' size on the page
    ex, ey = _edges(xa), _edges(ya)
    px = ax.transData.transform(np.column_stack([ex, np.full(ex.shape, ey[0])]))[:, 0]
    py = ax.transData.transform(np.column_stack([np.full(ey.shape, ex[0]), ey]))[:, 1]
    cell_w, cell_h = float(np.min(np.abs(np.diff(px)))), float(np.min(np.abs(np.diff(py))))
    longest = max(len(t) for t in labels.values())
    px_per_pt = fig.dpi / 72
    size = next((f for f in _CELL_FONTS
                 if 0.64 * f * px_per_pt * longest + 4 <= cell_w and 1.25 * f * px_per_pt + 2 <= cell_h), None)
    if size is None:
        return None
    for (i, j), text in labels.items():
        dark = norm(vals[i, j]) > 0.55
        ax.text(xa.values[i], ya.values[j], text, ha="center", va="center", fontsize=size,
                color="white" if dark else "black")
    return size


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def region_figure(grid: Grid, pair: tuple[int, int], slice_at: dict[str, float]):
    """Verdict map of every method over the swept pair (x = pair[0], y = pair[1])."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    xa, ya = grid.axes[pair[0]], grid.axes[pair[1]]
    methods = list(grid.spec.methods)
    fig, axes = _figure(len(methods))
    order = sorted(VERDICT_STYLE.values())
    cmap = ListedColormap([c for _, c, _ in order])
    norm = BoundaryNorm(np.arange(-0.5, len(order) + 0.5), cmap.N)
    seen: set[int] = set()
    for ax, m in zip(axes, methods, strict=True):
        codes = grid.project(grid.verdict_codes(m), pair, slice_at, "max")   # shape (nx, ny)
        seen.update(np.unique(codes).tolist())
        ax.pcolormesh(_edges(xa), _edges(ya), codes.T, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.5)
        _setup_axes(ax, xa, ya)
        n_cert = int((codes == VERDICT_STYLE["certified"][0]).sum())
        ax.set_title(f"{m}: {n_cert}/{codes.size} cells certified", fontsize=10)
    handles = [Patch(facecolor=c, edgecolor="#999999", label=lab) for code, c, lab in order if code in seen]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    _suptitle(fig, f"Verdicts over {xa.name} × {ya.name}", grid.spec, grid.projection_text(pair, slice_at))
    return fig


def bounds_figure(grid: Grid, method: str, pair: tuple[int, int], slice_at: dict[str, float]):
    """Certified ||S|| and ||Z|| bounds of ``method`` over the swept pair (log colour scale)."""
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Rectangle

    xa, ya = grid.axes[pair[0]], grid.axes[pair[1]]
    fields = [(f, lab) for f, lab in BOUND_FIELDS if np.isfinite(grid.numbers(method, f)).any()]
    fig, axes = _figure(len(fields))
    meshes = []
    for ax, (f, lab) in zip(axes, fields, strict=False):
        vals = grid.project(grid.numbers(method, f), pair, slice_at, "min")
        ax.set_facecolor("#d9d9d9")
        finite = vals[np.isfinite(vals)]
        positive = finite[finite > 0]
        if positive.size and positive.size == finite.size and positive.max() / positive.min() > 10:
            norm: Normalize = LogNorm(positive.min(), positive.max())
        else:
            norm = Normalize(finite.min(), finite.max() if finite.max() > finite.min() else finite.min() + 1)
        mesh = ax.pcolormesh(_edges(xa), _edges(ya), np.ma.masked_invalid(vals).T, cmap="viridis_r",
                             norm=norm, edgecolors="white", linewidth=0.5)
        fig.colorbar(mesh, ax=ax, label=lab + (" (log)" if isinstance(norm, LogNorm) else ""))
        _setup_axes(ax, xa, ya)
        if finite.size:
            i, j = np.unravel_index(np.nanargmin(np.where(np.isfinite(vals), vals, np.inf)), vals.shape)
            ex, ey = _edges(xa), _edges(ya)
            ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j], fill=False,
                                   edgecolor="red", linewidth=2.5, zorder=5))
        ax.set_title(f"{method}: {lab}\n(grey: not certified)", fontsize=10)
        meshes.append((ax, vals, norm))
    _suptitle(fig, f"Certified bounds over {xa.name} × {ya.name}", grid.spec,
              grid.projection_text(pair, slice_at, "smallest bound"))
    for ax, vals, norm in meshes:
        annotate_cells(fig, ax, xa, ya, vals, norm)
    return fig


def line_figures(grid: Grid, slice_at: dict[str, float], bound_ms: list[str]):
    """One swept quantity: verdict strip per method, and bounds along the axis."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    xa = grid.axes[0]
    methods = list(grid.spec.methods)
    order = sorted(VERDICT_STYLE.values())
    cmap = ListedColormap([c for _, c, _ in order])
    norm = BoundaryNorm(np.arange(-0.5, len(order) + 0.5), cmap.N)
    fig, (ax,) = _figure(1, height=1.8 + 0.45 * len(methods))
    codes = np.array([grid.verdict_codes(m) for m in methods])
    ax.pcolormesh(_edges(xa), np.arange(len(methods) + 1), codes, cmap=cmap, norm=norm,
                  edgecolors="white", linewidth=0.5)
    ax.set_yticks(np.arange(len(methods)) + 0.5)
    ax.set_yticklabels(methods)
    if xa.log_scale:
        ax.set_xscale("log")
    ax.set_xlabel(LABELS.get(xa.name, xa.name) + (" (log)" if xa.log_scale else ""))
    seen = set(np.unique(codes).tolist())
    fig.legend(handles=[Patch(facecolor=c, edgecolor="#999999", label=lab) for code, c, lab in order if code in seen],
               loc="outside lower center", ncols=5, frameon=False)
    _suptitle(fig, f"Verdicts along {xa.name}", grid.spec, grid.projection_text((0,), slice_at))
    figs = [("region_" + xa.name, fig)]
    for m in bound_ms:
        fig2, (ax2,) = _figure(1)
        for f, lab in BOUND_FIELDS:
            v = grid.numbers(m, f)
            if np.isfinite(v).any():
                ax2.plot(xa.values, v, marker="o", label=lab)
        ax2.set_yscale("log")
        if xa.log_scale:
            ax2.set_xscale("log")
        ax2.set_xlabel(LABELS.get(xa.name, xa.name))
        ax2.set_ylabel("certified bound (log); gaps: not certified")
        ax2.legend()
        ax2.grid(True, which="both", alpha=0.3)
        _suptitle(fig2, f"{m}: certified bounds along {xa.name}", grid.spec)
        figs.append((f"bounds_{_safe(m)}_{xa.name}", fig2))
    return figs


def _safe(name: str) -> str:
    return name.replace("-", "_")


# ----------------------------------------------------------------------------- tables
def verdict_summary(spec: GridSpec, records: Sequence[dict]) -> list[dict]:
    """Per method: counts of each re-derived verdict, of contradicted rows and of points not computed yet."""
    rows = []
    for m in spec.methods:
        counts = {v: 0 for v in ("certified", "infeasible", "unknown", "error", "contradicted")}
        secs = []
        for r in records:
            v = _verdict(r, m)
            counts[v if v in counts else "error"] += 1
            s = _number(r, m, "seconds")
            if math.isfinite(s):
                secs.append(s)
        rows.append({"method": m, **counts, "not computed": spec.n_points - len(records),
                     "mean seconds": (sum(secs) / len(secs)) if secs else math.nan})
    return rows


def best_gain_sets(spec: GridSpec, records: Sequence[dict], n: int = 10) -> tuple[str | None, list[dict]]:
    """The ``n`` certified points with the smallest ||S|| bound (then ||Z||).

    Ranks by the required method when it reports bounds, otherwise by the
    first method that does; with no bounds anywhere, lists certified points
    of the required method in grid order.  Returns ``(method, rows)``.
    """
    bms = bound_methods(spec, records)
    method = spec.require if spec.require in bms else (bms[0] if bms else spec.require)
    cert = [r for r in records if _verdict(r, method) == "certified"]

    def key(r):
        s, z = _number(r, method, "S_norm"), _number(r, method, "Z_norm")
        return (s if math.isfinite(s) else math.inf, z if math.isfinite(z) else math.inf, r["index"])

    cert.sort(key=key)
    rows = []
    for r in cert[:n]:
        row = {**{g: r["gains"][g] for g in GAIN_NAMES}, "L": r["disturbance"]["L"],
               "L_dot": r["disturbance"]["L_dot"]}
        entry = r["methods"].get(_method_key(method), {})
        for f in ("S_norm", "Z_norm", "S_bound_kind"):
            if entry.get(f) is not None:
                row[f] = entry[f]
        slack = entry.get("min_float_slack", entry.get("float_margin"))
        if slack is not None:
            row["re-check slack"] = slack
        if entry.get("exact") is not None:
            row["exact"] = entry["exact"]
        for m in spec.methods:                       # other methods' headline numbers
            other = r["methods"].get(_method_key(m), {})
            if m != method:
                row[f"{m}"] = other.get("verdict", "—")
                if other.get("T_bound") is not None:
                    row[f"{m} T_bound"] = other["T_bound"]
        rows.append(row)
    return (method if cert else None), rows


def write_csv(path: Path, spec: GridSpec, records: Sequence[dict]) -> None:
    """``results.csv``: index, key, the six quantities, ``passed``, then ``method.field`` columns.

    ``passed`` and ``method.verdict`` are re-derived from the evidence
    (``contradicted`` when the stored verdict is not supported);
    ``method.claimed`` is the stored verdict and ``method.evidence`` what the
    re-check found.  The certificate data itself stays in ``results.jsonl``.
    """
    fields_by_method: dict[str, list[str]] = {}
    for m in spec.methods:
        seen: list[str] = ["verdict", "claimed", "evidence"]
        for r in records:
            for k in r.get("methods", {}).get(_method_key(m), {}):
                if k not in seen and k not in ("reason", "certificate"):
                    seen.append(k)
        seen.append("reason")
        fields_by_method[m] = seen
    header = ["index", "key", *DIMENSIONS, "passed"] + [f"{m}.{f}" for m in spec.methods for f in fields_by_method[m]]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in records:
        vals = {**r["gains"], **r["disturbance"]}
        row = [r["index"], r["key"], *(vals[d] for d in DIMENSIONS), row_passed(r, spec.require, checked(r))]
        for m in spec.methods:
            entry = dict(r.get("methods", {}).get(_method_key(m), {}))
            v = checked(r).get(_method_key(m))
            entry["claimed"] = entry.get("verdict")
            entry["verdict"] = "missing" if v is None else v.shown
            entry["evidence"] = "" if v is None else v.detail
            row += ["" if entry.get(f) is None else entry.get(f) for f in fields_by_method[m]]
        w.writerow(row)
    publish(path, buf.getvalue())


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


# ----------------------------------------------------------------------------- the report
def build_report(out: Path, *, slice_at: Sequence[str] | dict | None = None, top: int = 10) -> ReportFiles:
    """Write ``report.html``, ``report.md``, ``results.csv`` and the PNG figures into ``out``.

    Parameters
    ----------
    out : Path
        A sweep directory (``sweep.json`` + ``results.jsonl``); it may be
        incomplete (missing points are drawn as "not computed").
    slice_at : list of "NAME=VALUE" or dict, optional
        Fix swept quantities not on a heatmap's axes at the nearest grid
        value; the others are projected (best over them).
    top : int
        Number of best gain sets listed.

    Raises
    ------
    BadInputError
        ``out`` is not a readable sweep directory, or a bad ``slice_at``.
    """
    out = Path(out)
    spec, records = load_sweep(out)
    sl = parse_slice(spec, slice_at)
    try:
        return _build(out, spec, records, sl, top)
    except OSError as exc:
        raise BadInputError(f"cannot write the report into {out}: {exc.strerror or exc}") from None


def _build(out: Path, spec: GridSpec, records: list[dict], sl: dict[str, float], top: int) -> ReportFiles:
    grid = Grid(spec, records)
    bms = bound_methods(spec, records)
    figures: list[tuple[str, str, bytes]] = []      # (file stem, caption, png)
    n_sw = len(grid.axes)
    if n_sw >= 2:
        for pair in itertools.combinations(range(n_sw), 2):
            xa, ya = grid.axes[pair[0]], grid.axes[pair[1]]
            proj = grid.projection_text(pair, sl)
            fig = region_figure(grid, pair, sl)
            figures.append((f"region_{xa.name}_{ya.name}", f"Verdicts over {xa.name} × {ya.name}"
                            + (f" — {proj}" if proj else ""), _png(fig)))
            for m in bms:
                fig = bounds_figure(grid, m, pair, sl)
                figures.append((f"bounds_{_safe(m)}_{xa.name}_{ya.name}",
                                f"{m}: certified ‖S‖ and ‖Z‖ bounds over {xa.name} × {ya.name}"
                                + (f" — {grid.projection_text(pair, sl, 'smallest bound')}" if proj else ""),
                                _png(fig)))
    elif n_sw == 1:
        for stem, fig in line_figures(grid, sl, bms):
            figures.append((stem, stem.replace("_", " "), _png(fig)))
    fig_paths = []
    for stem, _, png in figures:
        fig_paths.append(publish(out / f"{stem}.png", png, fsync=False))

    csv_path = out / "results.csv"
    write_csv(csv_path, spec, records)
    summary = verdict_summary(spec, records)
    best_method, best = best_gain_sets(spec, records, top)
    if n_sw > 2:
        projection = ("More than two quantities are swept: each heatmap shows "
                      + ("the slice given by --slice where set, and " if sl else "")
                      + "the best outcome over the quantities not on its axes (a cell is certified if "
                        "some value of them certifies; bounds are the smallest certified).")
    else:
        projection = ""
    sections = _sections(spec, records, summary, best_method, best, projection)
    md_path, html_path = out / "report.md", out / "report.html"
    publish(md_path, _markdown(sections, figures))
    publish(html_path, _html(sections, figures))
    return ReportFiles(html_path, md_path, csv_path, fig_paths, len(records), spec.n_points, projection,
                       [(r["key"], v.method, v.claimed, v.verdict, v.detail) for r, v in contradictions(records)],
                       sum(row_passed(r, spec.require, checked(r)) for r in records))


def _sections(spec, records, summary, best_method, best, projection) -> dict:
    swept = spec.swept
    fixed = [a for a in spec.axes if not a.swept]
    grid_rows = [[a.name, a.spec, a.kind + (" (log axis)" if a.log_scale else ""), str(len(a.values)),
                  f"{a.values[0]:.4g} … {a.values[-1]:.4g}"] for a in swept]
    fixed_txt = ", ".join(f"{a.name} = {a.values[0]:.6g}" for a in fixed)
    summary_rows = [[r["method"], str(r["certified"]), str(r["infeasible"]), str(r["unknown"]), str(r["error"]),
                     str(r["not computed"]), str(r["contradicted"]), _fmt(r["mean seconds"])] for r in summary]
    bad = [[str(r["index"]), r["key"], v.method, v.claimed, v.verdict, v.detail] for r, v in contradictions(records)]
    best_cols = list(best[0].keys()) if best else []
    best_rows = [[str(i + 1)] + [_fmt(row.get(c)) for c in best_cols] for i, row in enumerate(best)]
    return {
        "title": "gainsynth sweep report",
        "intro": (f"{len(records)} of {spec.n_points} grid points computed; methods: {', '.join(spec.methods)} "
                  f"(required: {spec.require}).  Fixed: {fixed_txt or 'nothing'}."),
        "grid": (["quantity", "range", "kind", "points", "values"], grid_rows),
        "summary": (["method", "certified", "infeasible", "unknown", "error", "not computed",
                     "contradicted", "mean s/point"], summary_rows),
        "contradicted": (["index", "key", "method", "stored verdict", "evidence proves", "re-check"], bad),
        "best_method": best_method,
        "best": (["#"] + best_cols, best_rows),
        "projection": projection,
        "legend": ("Every verdict is re-derived from the certificate data stored in its row, never read off "
                   "the stored label.  Colours: green = certified, red = infeasible, yellow = unknown (no verdict, "
                   "e.g. solver inaccurate), purple = error, black = stored verdict contradicted by its evidence, "
                   "light grey = not computed yet.  Bound heatmaps: darker = "
                   "larger bound, grey = not certified, red outline = smallest bound."),
    }


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    if not rows:
        return "_none_\n"
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _markdown(s: dict, figures) -> str:
    parts = [f"# {s['title']}\n\n", s["intro"] + "\n\n"]
    if s["contradicted"][1]:
        parts += [f"## FAILURE: {len(s['contradicted'][1])} stored verdicts contradicted by their evidence\n\n",
                  _md_table(*s["contradicted"]), "\n"]
    parts += ["## Grid\n\n", _md_table(*s["grid"]), "\n## Verdicts per method\n\n", _md_table(*s["summary"])]
    parts.append("\n## Best gain sets\n\n")
    if s["best_method"]:
        parts.append(f"Certified by `{s['best_method']}`, smallest ‖S‖ bound first.\n\n")
        parts.append(_md_table(*s["best"]))
    else:
        parts.append("No grid point is certified.\n")
    parts.append("\n## Figures\n\n")
    if s["projection"]:
        parts.append(s["projection"] + "\n\n")
    parts.append(s["legend"] + "\n\n")
    if not figures:
        parts.append("No quantity is swept: no figures.\n")
    for stem, caption, _ in figures:
        parts.append(f"### {caption}\n\n![{caption}]({stem}.png)\n\n")
    parts.append("All points: [results.csv](results.csv); raw records: [results.jsonl](results.jsonl).\n")
    return "".join(parts)


_CSS = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
        "text-align:right}th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}"
        ".failure{color:#b00020}img{max-width:100%;border:1px solid #eee}figure{margin:1.5em 0}"
        "figcaption{font-size:.9em;color:#555}")


def _html_table(header: list[str], rows: list[list[str]]) -> str:
    if not rows:
        return "<p><em>none</em></p>"
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    b = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def _html(s: dict, figures) -> str:
    e = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{e(s['title'])}</title>"
             f"<style>{_CSS}</style></head><body>", f"<h1>{e(s['title'])}</h1><p>{e(s['intro'])}</p>"]
    if s["contradicted"][1]:
        parts += [f"<h2 class='failure'>FAILURE: {len(s['contradicted'][1])} stored verdicts contradicted by "
                  "their evidence</h2>", _html_table(*s["contradicted"])]
    parts += ["<h2>Grid</h2>", _html_table(*s["grid"]), "<h2>Verdicts per method</h2>", _html_table(*s["summary"]),
             "<h2>Best gain sets</h2>"]
    if s["best_method"]:
        parts.append(f"<p>Certified by <code>{e(s['best_method'])}</code>, smallest ‖S‖ bound first.</p>")
        parts.append(_html_table(*s["best"]))
    else:
        parts.append("<p>No grid point is certified.</p>")
    parts.append("<h2>Figures</h2>")
    if s["projection"]:
        parts.append(f"<p>{e(s['projection'])}</p>")
    parts.append(f"<p>{e(s['legend'])}</p>")
    if not figures:
        parts.append("<p>No quantity is swept: no figures.</p>")
    for _stem, caption, png in figures:
        b64 = base64.b64encode(png).decode("ascii")
        parts.append(f"<figure><img alt='{e(caption)}' src='data:image/png;base64,{b64}'>"
                     f"<figcaption>{e(caption)}</figcaption></figure>")
    parts.append("<p>All points: results.csv; raw records: results.jsonl (next to this file).</p></body></html>")
    return "".join(parts)
