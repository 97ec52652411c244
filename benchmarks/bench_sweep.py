"""Sweep throughput (gain sets / s, full default certify) for several executors, side by side.

Configurations (same grid, same methods):

``naive loop``
    one process, one point after another, every CVXPY problem rebuilt and
    recompiled per point (the families' per-process caches are dropped before
    each point): what a script calling ``certify`` in a fresh interpreter per
    gain set would get, minus interpreter start-up.
``inline``
    one process, caches kept (``--executor inline``).
``process x1``, ``process x2``
    ``--executor process --workers N``.
``dask x2``
    ``--executor dask --workers 2`` (a LocalCluster of 2 worker processes).

Throughput is measured *after* a warm-up that builds every worker's caches
(compiled problems, symbolic proofs), and also reported end-to-end including
pool start-up.  The per-method breakdown comes from the per-method times in
``results.jsonl``.

Run:  ``python benchmarks/bench_sweep.py [--points 24] [--methods all] [--skip-naive]``
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gainsynth.sweep import RESULTS_FILE, GridSpec, run_chunk, run_sweep


def drop_compiled_problems() -> list[str]:
    """Forget the families' compiled CVXPY problems in this process (naive baseline)."""
    dropped = []
    try:
        from gainsynth.families import ellipsoid
        if getattr(ellipsoid, "_CACHE", None):
            ellipsoid._CACHE.clear()
            dropped.append("ellipsoid._CACHE")
    except ImportError:
        pass
    try:
        from gainsynth.families import finite_time
        if getattr(finite_time, "_SDP", None) is not None:
            finite_time._SDP = None
            dropped.append("finite_time._SDP")
    except ImportError:
        pass
    return dropped


def _warm(methods, require, options):
    """Build this worker's caches on a point that is not on the grid."""
    from gainsynth.gains import PAPER_L, PAPER_L_DOT
    vals = {"k1": 30.0, "k2": 1.0, "k3": 0.5, "k4": 0.001, "L": PAPER_L, "L_dot": PAPER_L_DOT}
    run_chunk([(0, "warm", vals)], methods, require, options)
    time.sleep(0.3)           # let the pool hand the next warm-up task to another worker
    return os.getpid()


def breakdown(out: Path) -> dict:
    """Mean seconds per point per method (and the ellipsoid's solver share) from results.jsonl."""
    recs = [json.loads(l) for l in (out / RESULTS_FILE).read_text().splitlines()]
    per: dict = {}
    for r in recs:
        for m, e in r["methods"].items():
            per.setdefault(m, {"seconds": [], "solver_seconds": [], "n_solves": []})
            per[m]["seconds"].append(e.get("seconds", 0.0))
            for k in ("solver_seconds", "n_solves"):
                if isinstance(e.get(k), (int, float)):
                    per[m][k].append(e[k])
    return {m: {k: statistics.fmean(v) for k, v in d.items() if v} for m, d in per.items()}


def timed_sweep(spec: GridSpec, label: str, kind: str, workers: int, tmp: Path) -> dict:
    from gainsynth.executors import open_executor
    out = tmp / label.replace(" ", "_")
    t_open = time.perf_counter()
    with open_executor(kind, workers) as (ex, desc, _slots):
        if kind == "dask":
            client = ex._client if hasattr(ex, "_client") else None
            if client is not None:
                client.run(_warm, list(spec.methods), spec.require, spec.options)
            else:  # pragma: no cover
                [f.result() for f in [ex.submit(_warm, list(spec.methods), spec.require, spec.options)
                                      for _ in range(workers)]]
        elif kind != "inline":
            pids = {f.result() for f in [ex.submit(_warm, list(spec.methods), spec.require, spec.options)
                                         for _ in range(workers)]}
            if len(pids) < workers:
                print(f"  note: warm-up reached {len(pids)} of {workers} workers", file=sys.stderr)
        else:
            _warm(list(spec.methods), spec.require, spec.options)
        t_warm = time.perf_counter() - t_open
        s = run_sweep(spec, out, executor=ex, workers=workers, progress=False)
    total = time.perf_counter() - t_open
    return {"label": label, "desc": desc, "rate": s.computed / s.seconds, "seconds": s.seconds,
            "startup": t_warm, "end_to_end_rate": s.computed / total, "breakdown": breakdown(out)}


def naive_loop(spec: GridSpec, tmp: Path) -> dict:
    from gainsynth.pipeline import flat_options, run_methods
    from gainsynth.gains import Disturbance, Gains
    pts = list(spec.points())
    _warm(list(spec.methods), spec.require, spec.options)      # symbolic proofs etc. stay cached
    per = {m: [] for m in spec.methods}
    # the naive baseline compiles every point afresh: no on-disk compile cache either
    _saved_cache = os.environ.get("GAINSYNTH_CACHE_DIR")
    os.environ["GAINSYNTH_CACHE_DIR"] = "off"
    t0 = time.perf_counter()
    dropped: set = set()
    for p in pts:
        dropped.update(drop_compiled_problems())
        g = Gains(*p.gains)
        d = Disturbance(p.values["L"], p.values["L_dot"])
        for m in spec.methods:
            t = time.perf_counter()
            run_methods(g, d, methods=(m,), require=m, options=flat_options(spec.options, (m,), strict=False))
            per[m].append(time.perf_counter() - t)
    dt = time.perf_counter() - t0
    if _saved_cache is None:
        os.environ.pop("GAINSYNTH_CACHE_DIR", None)
    else:
        os.environ["GAINSYNTH_CACHE_DIR"] = _saved_cache
    return {"label": "naive loop", "desc": "1 process, problems rebuilt per point, disk cache off (dropped: "
            + (", ".join(sorted(dropped)) or "nothing cached") + ")", "rate": len(pts) / dt, "seconds": dt,
            "startup": 0.0, "end_to_end_rate": len(pts) / dt,
            "breakdown": {m.replace("-", "_"): {"seconds": statistics.fmean(v)} for m, v in per.items()}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=24, help="grid points (k1 x k3, about square)")
    ap.add_argument("--methods", default="all")
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args(argv)
    n1 = max(2, round(args.points ** 0.5))
    n3 = max(2, round(args.points / n1))
    spec = GridSpec.build({"k1": f"5:50:{n1}", "k3": f"0.1:5:log{n3}"}, args.methods)
    print("command:", " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    print(f"grid: k1 5:50:{n1} x k3 0.1:5:log{n3} = {spec.n_points} points; methods {','.join(spec.methods)}; "
          f"CPUs available: {len(os.sched_getaffinity(0))}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if not args.skip_naive:
            rows.append(naive_loop(spec, tmp))
        rows.append(timed_sweep(spec, "inline", "inline", 1, tmp))
        rows.append(timed_sweep(spec, "process x1", "process", 1, tmp))
        rows.append(timed_sweep(spec, "process x2", "process", 2, tmp))
        if not args.skip_dask:
            rows.append(timed_sweep(spec, "dask x2", "dask", 2, tmp))
    base = rows[0]["rate"]
    print(f"\n{'config':<12} {'pts/s':>8} {'x ' + rows[0]['label']:>14} {'sweep s':>8} {'startup s':>9} "
          f"{'e2e pts/s':>9}  per-method mean s/point")
    for r in rows:
        bd = ", ".join(f"{m} {d['seconds']:.4f}" + (f" (solver {d['solver_seconds']:.4f}, {d['n_solves']:.0f} solves)"
                                                     if "solver_seconds" in d else "")
                       for m, d in r["breakdown"].items())
        print(f"{r['label']:<12} {r['rate']:8.2f} {r['rate'] / base:14.2f} {r['seconds']:8.2f} {r['startup']:9.2f} "
              f"{r['end_to_end_rate']:9.2f}  {bd}")
        print(f"{'':<12} ({r['desc']})")
    print("\npts/s: after warm-up (caches built); e2e: including pool start-up and warm-up.")


if __name__ == "__main__":
    main()
