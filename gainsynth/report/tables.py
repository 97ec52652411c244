"""Tables of a sweep report: verdict counts, best gain sets, results.csv."""
from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gainsynth.report.data import BOUND_FIELDS, _method_key, _number, _seconds, _verdict, bound_methods, checked
from gainsynth.sweep import DIMENSIONS, GAIN_NAMES, GridSpec
from gainsynth.sweep.evidence import row_passed
from gainsynth._io import atomic_write

__all__ = ["best_gain_sets", "verdict_summary", "write_csv"]


def verdict_summary(spec: GridSpec, records: Sequence[dict]) -> list[dict]:
    """Per method: counts of each re-derived verdict, of contradicted rows and of points not computed yet."""
    rows = []
    for m in spec.methods:
        counts = {v: 0 for v in ("certified", "infeasible", "unknown", "error", "contradicted")}
        secs = []
        for r in records:
            v = _verdict(r, m)
            counts[v if v in counts else "error"] += 1
            s = _seconds(r, m)
            if math.isfinite(s):
                secs.append(s)
        rows.append({"method": m, **counts, "not computed": spec.n_points - len(records),
                     "mean seconds": (sum(secs) / len(secs)) if secs else math.nan})
    return rows


def _bound_names(records: Sequence[dict], method: str) -> list[str]:
    """Names of the bounds ``method``'s re-checks derived on ``records`` (``S_norm``, ``Z_norm`` first)."""
    names = [f for f, _ in BOUND_FIELDS]
    for r in records:
        v = checked(r).get(_method_key(method))
        names += [k for k in (v.bounds if v is not None else {}) if k not in names]
    return [n for n in names if any(math.isfinite(_number(r, method, n)) for r in records)]


def best_gain_sets(spec: GridSpec, records: Sequence[dict], n: int = 10) -> tuple[str | None, list[dict]]:
    """The ``n`` certified points with the smallest ||S|| bound (then ||Z||).

    Ranks by the required method when its re-checks derive bounds, otherwise by
    the first method whose do; with no bounds anywhere, lists certified points
    of the required method in grid order.  Every number is the one re-derived
    from the row's certificate (:func:`gainsynth.report.data._number`), and the
    other methods' columns show their re-derived verdicts, never a stored label.
    Returns ``(method, rows)``.
    """
    bms = bound_methods(spec, records)
    method = spec.require if spec.require in bms else (bms[0] if bms else spec.require)
    cert = [r for r in records if _verdict(r, method) == "certified"]

    def key(r):
        s, z = _number(r, method, "S_norm"), _number(r, method, "Z_norm")
        return (s if math.isfinite(s) else math.inf, z if math.isfinite(z) else math.inf, r["index"])

    cert.sort(key=key)
    shown = {m: _bound_names(cert, m) for m in spec.methods}
    rows = []
    for r in cert[:n]:
        row = {**{g: r["gains"][g] for g in GAIN_NAMES}, "L": r["disturbance"]["L"],
               "L_dot": r["disturbance"]["L_dot"]}
        for f in shown[method]:
            row[f] = _number(r, method, f)
        for m in spec.methods:                       # other methods: re-derived verdict and bounds
            if m != method:
                row[m] = _verdict(r, m)
                for f in shown[m]:
                    row[f"{m} {f}"] = _number(r, m, f)
        rows.append(row)
    return (method if cert else None), rows


def write_csv(path: Path, spec: GridSpec, records: Sequence[dict]) -> None:
    """``results.csv``: index, key, the six quantities, ``passed``, then ``method.field`` columns.

    ``passed`` and ``method.verdict`` are re-derived from the evidence
    (``contradicted`` when a stored verdict or bound is not supported);
    ``method.claimed`` is the stored claim and ``method.evidence`` what the
    re-check found.  The bound columns (``method.S_norm``, ...) hold the bounds
    the re-check derived itself, empty unless the verdict re-derives certified; a
    row's stored copies of them, and its other stored numbers, are claims and are
    not copied (they stay in ``results.jsonl``).  ``method.seconds`` is the
    stored run time, ``method.reason`` the stored reason.
    """
    bounds_by_method = {m: _bound_names(records, m) for m in spec.methods}
    fields_by_method = {m: ["verdict", "claimed", "evidence", *bounds_by_method[m], "seconds", "reason"]
                        for m in spec.methods}
    header = ["index", "key", *DIMENSIONS, "passed"] + [f"{m}.{f}" for m in spec.methods for f in fields_by_method[m]]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in records:
        vals = {**r["gains"], **r["disturbance"]}
        row = [r["index"], r["key"], *(vals[d] for d in DIMENSIONS), row_passed(r, spec.require, checked(r))]
        for m in spec.methods:
            stored = r.get("methods", {}).get(_method_key(m), {})
            stored = stored if isinstance(stored, dict) else {}
            v = checked(r).get(_method_key(m))
            secs = _seconds(r, m)
            entry: dict[str, Any] = {"claimed": None if v is None else v.claim,
                                     "verdict": "missing" if v is None else v.shown,
                                     "evidence": "" if v is None else v.detail,
                                     "seconds": secs if math.isfinite(secs) else None,
                                     "reason": stored.get("reason")}
            for f in bounds_by_method[m]:
                x = _number(r, m, f)
                entry[f] = x if math.isfinite(x) else None
            row += ["" if entry.get(f) is None else entry.get(f) for f in fields_by_method[m]]
        w.writerow(row)
    atomic_write(path, buf.getvalue())


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)
