"""Files written after a circuit run: segment table, Table 2 comparison, figures.

Every file is written atomically (:func:`gainsynth._io.atomic_write`): it is either
absent, its old content, or its complete new content, and no temporary file is left
behind on failure.  matplotlib is imported only when figures are written.
"""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from gainsynth._io import atomic_write
from gainsynth.circuit.errors import CircuitError

__all__ = ["DEFAULT_TOLERANCE", "TABLE_FILES", "compare_with_expected", "comparison_summary", "comparison_markdown",
           "prepare_out_dir", "write_outputs"]

#: The non-figure files :func:`write_outputs` may write (figures: :data:`gainsynth.circuit.plots.FIGURES`).
TABLE_FILES = ("segments.json", "table2_comparison.json", "table2_comparison.md", "trajectory.npz")

#: End-point tolerance (m) of the comparison with Table 2.
DEFAULT_TOLERANCE = 0.1


def _fmt_point(p):
    return "(" + ", ".join(f"{float(v):.3f}" for v in p) + ")"


def compare_with_expected(result, tolerance=DEFAULT_TOLERANCE):
    """Compare each segment's simulated end point with the published one.

    Parameters
    ----------
    result : CircuitResult
        A finished run.
    tolerance : float
        Pass threshold on the Euclidean distance (m).

    Returns
    -------
    list of dict
        One row per segment that lists ``expected_end`` (Table 2 for the
        paper circuit): ``index`` (1-based, as in Table 2), ``name``, ``t0``,
        ``t1``, ``simulated_end``, ``published_end``, ``difference`` (per
        axis), ``distance`` and ``passed``.
    """
    rows = []
    for seg in result.segments:
        if seg.expected_end is None:
            continue
        difference = seg.end - seg.expected_end
        distance = float(np.linalg.norm(difference))
        rows.append({"index": seg.index + 1, "name": seg.name, "t0": seg.t0, "t1": seg.t1,
                     "simulated_end": [float(v) for v in seg.end],
                     "published_end": [float(v) for v in seg.expected_end],
                     "difference": [float(v) for v in difference],
                     "distance": distance, "passed": bool(distance <= tolerance)})
    return rows


def comparison_summary(rows, tolerance=DEFAULT_TOLERANCE):
    """Counts of a comparison: ``{"tolerance", "compared", "within", "all_within", "worst"}``.

    ``worst`` is ``{"index", "name", "distance"}`` of the largest distance (None without rows).
    """
    worst = max(rows, key=lambda r: r["distance"]) if rows else None
    return {"tolerance": tolerance, "compared": len(rows), "within": sum(r["passed"] for r in rows),
            "all_within": bool(rows) and all(r["passed"] for r in rows),
            "worst": None if worst is None else {"index": worst["index"], "name": worst["name"],
                                                 "distance": worst["distance"]}}


def comparison_markdown(rows, tolerance=DEFAULT_TOLERANCE, *, title="Comparison with Table 2"):
    """Render :func:`compare_with_expected` rows as a Markdown table."""
    lines = [f"# {title}", "",
             f"End point of each segment, simulated vs published; pass if the distance is "
             f"<= {tolerance:g} m.", "",
             "| # | segment | t0 (s) | t1 (s) | simulated end | published end | distance (m) | result |",
             "| ---: | :--- | ---: | ---: | :---: | :---: | ---: | :---: |"]
    for r in rows:
        lines.append(f"| {r['index']} | {r['name']} | {r['t0']:g} | {r['t1']:g} | "
                     f"{_fmt_point(r['simulated_end'])} | {_fmt_point(r['published_end'])} | "
                     f"{r['distance']:.3f} | {'pass' if r['passed'] else 'FAIL'} |")
    if rows:
        worst = max(rows, key=lambda r: r["distance"])
        passed = sum(r["passed"] for r in rows)
        lines += ["", f"{passed}/{len(rows)} segments within {tolerance:g} m; worst: segment "
                      f"{worst['index']} ({worst['name']}) at {worst['distance']:.3f} m."]
    return "\n".join(lines) + "\n"


def _json_bytes(payload):
    return (json.dumps(payload, indent=2, allow_nan=False) + "\n").encode("utf-8")


def prepare_out_dir(out_dir):
    """Create ``out_dir`` (and parents) or raise :class:`CircuitError` naming it.

    Called before the simulation so that a bad output directory never costs a run.
    """
    out_dir = Path(out_dir).expanduser()
    if out_dir.exists() and not out_dir.is_dir():
        raise CircuitError(f"cannot write outputs to {str(out_dir)!r}: it exists and is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CircuitError(f"cannot create output directory {str(out_dir)!r}: {exc.strerror or exc}") from None
    return out_dir


def write_outputs(result, out_dir, *, tolerance=DEFAULT_TOLERANCE, plots=True, trajectory=True):
    """Write the run's files into ``out_dir``, each atomically.

    Files: ``segments.json`` (``{"segments": [{"name", "t0", "t1", "start",
    "end", ...}], ...}``), ``table2_comparison.json`` and
    ``table2_comparison.md`` (only rows for segments with published end
    points), the figures of :mod:`gainsynth.circuit.plots` (if ``plots``) and
    ``trajectory.npz`` with the time histories (if ``trajectory``).  Tables come
    first, figures last.

    Parameters
    ----------
    result : CircuitResult
        A finished run (:func:`~gainsynth.circuit.run_circuit` never returns a
        diverged one, so nothing written here holds NaN).
    out_dir : path
        Output directory (created if needed).
    tolerance : float
        Pass threshold of the comparison (m).
    plots, trajectory : bool
        Whether to write the PNG figures and the ``.npz`` histories.

    Returns
    -------
    dict of str to Path
        File name to written path.

    Raises
    ------
    CircuitError
        ``out_dir`` is not a directory and cannot be created.
    OSError
        A write failed (the file in question is left untouched).
    """
    out_dir = prepare_out_dir(out_dir)
    written = {}

    def put(name, data):
        written[name] = atomic_write(out_dir / name, data)

    circuit = result.circuit
    put("segments.json", _json_bytes({
        "circuit": circuit.name, "source": circuit.source, "options": result.options.describe(),
        "kernel_seconds": result.elapsed, "samples": int(result.t.size),
        "segments": [s.to_dict() for s in result.segments]}))
    rows = compare_with_expected(result, tolerance)
    summary = comparison_summary(rows, tolerance)
    put("table2_comparison.json", _json_bytes({
        "circuit": circuit.name, "tolerance": tolerance, "all_passed": summary["all_within"],
        "within": summary["within"], "compared": summary["compared"], "worst": summary["worst"],
        "rows": rows}))
    put("table2_comparison.md", comparison_markdown(rows, tolerance))
    if trajectory:
        buffer = io.BytesIO()
        np.savez_compressed(buffer, t=result.t, positions=result.positions,
                            velocities=result.velocities, errors=result.errors,
                            controls=result.controls, sliding=result.sliding,
                            integrators=result.integrators, disturbances=result.disturbances,
                            segment_index=result.segment_index, references=result.references)
        put("trajectory.npz", buffer.getvalue())
    if plots:
        from gainsynth.circuit.plots import render_all
        for name, png in render_all(result):
            put(name, png)
    return written
