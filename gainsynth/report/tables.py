"""Tables of a sweep report: verdict counts, best gain sets, results.csv."""
from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gainsynth.report.data import _method_key, _number, _verdict, bound_methods, checked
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
    atomic_write(path, buf.getvalue())


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)
