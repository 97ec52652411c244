"""Files written after a circuit run: segment table, Table 2 comparison, figures."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_TOLERANCE", "compare_with_expected", "comparison_markdown", "write_outputs"]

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


def _json_dump(path, payload):
    path.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")


def write_outputs(result, out_dir, *, tolerance=DEFAULT_TOLERANCE, plots=True, trajectory=True):
    """Write the run's files into ``out_dir``.

    Files: ``segments.json`` (``{"segments": [{"name", "t0", "t1", "start",
    "end", ...}], ...}``), ``table2_comparison.json`` and
    ``table2_comparison.md`` (only rows for segments with published end
    points), the figures of :mod:`gainsynth.circuit.plots` (if ``plots``) and
    ``trajectory.npz`` with the time histories (if ``trajectory``).

    Parameters
    ----------
    result : CircuitResult
        A finished run.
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
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    circuit = result.circuit
    segments_path = out_dir / "segments.json"
    _json_dump(segments_path, {
        "circuit": circuit.name, "source": circuit.source, "options": result.options.describe(),
        "kernel_seconds": result.elapsed, "samples": int(result.t.size),
        "segments": [s.to_dict() for s in result.segments]})
    written[segments_path.name] = segments_path

    rows = compare_with_expected(result, tolerance)
    worst = max(rows, key=lambda r: r["distance"]) if rows else None
    comparison_path = out_dir / "table2_comparison.json"
    _json_dump(comparison_path, {
        "circuit": circuit.name, "tolerance": tolerance,
        "all_passed": bool(rows) and all(r["passed"] for r in rows),
        "worst": None if worst is None else {"index": worst["index"], "name": worst["name"],
                                             "distance": worst["distance"]},
        "rows": rows})
    written[comparison_path.name] = comparison_path
    markdown_path = out_dir / "table2_comparison.md"
    markdown_path.write_text(comparison_markdown(rows, tolerance), encoding="utf-8")
    written[markdown_path.name] = markdown_path

    if trajectory:
        npz_path = out_dir / "trajectory.npz"
        np.savez_compressed(npz_path, t=result.t, positions=result.positions,
                            velocities=result.velocities, errors=result.errors,
                            controls=result.controls, sliding=result.sliding,
                            integrators=result.integrators, disturbances=result.disturbances,
                            segment_index=result.segment_index, references=result.references)
        written[npz_path.name] = npz_path
    if plots:
        from gainsynth.circuit.plots import plot_all
        written.update(plot_all(result, out_dir))
    return written
