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
``dask x1``, ``dask x2``
    ``--executor dask --workers N`` (a LocalCluster of N worker processes); their ratio is
    the Dask scaling, and their results must be identical.
``main inline``, ``main process x2`` (with ``--base DIR``)
    the same configurations run by this script in a separate interpreter importing the
    package from ``DIR``, a checkout of main (``git worktree add /tmp/gs-base 95bb407``),
    interleaved with the new code's runs (base, new, base, new for ``--repeat`` rounds;
    median rate), so machine load hits both alike.

Every configuration's verdicts and bounds (from ``results.jsonl``) are compared with the
first one's: a speed-up that changed a verdict or a bound beyond rounding is reported.

Throughput is measured *after* a warm-up that builds every worker's caches
(compiled problems, symbolic proofs), and also reported end-to-end including
pool start-up.  The per-method breakdown comes from the per-method times in
``results.jsonl``.

Run:  ``python benchmarks/bench_sweep.py [--points 144] [--methods all] [--skip-naive] [--base DIR]``

The default grid is 12 x 12 = 144 points: at 36 points a 2-worker sweep is over in 0.75 s and the
last task's tail (the costly k1 = 5 row) is a visible part of it; the sweeps the rate is for are
larger (the issue's example is 20 x 20 x 5).  ``--points 36`` still runs the former grid.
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

# Import the package from the checkout under test, not from whatever ``pip install -e`` points
# at: this script's own tree, or the one named by GAINSYNTH_BENCH_TREE (the ``--base`` child).
# PYTHONPATH carries it to process-pool and dask workers.
TREE = Path(os.environ.get("GAINSYNTH_BENCH_TREE") or Path(__file__).resolve().parents[1])
sys.path.insert(0, str(TREE))
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(TREE), os.environ.get("PYTHONPATH")) if p)

from gainsynth.sweep import RESULTS_FILE, GridSpec, run_chunk, run_sweep  # noqa: E402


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


def fingerprint(out: Path) -> dict:
    """point key -> {method: (verdict, bounds...)}: what must not change with speed."""
    fp = {}
    for line in (out / RESULTS_FILE).read_text().splitlines():
        r = json.loads(line)
        fp[r["key"]] = {m: (e.get("verdict"), *(round(float(e[k]), 6) for k in sorted(e)
                                                 if k in ("S_norm", "Z_norm", "T_bound_per_unit_zeta0", "eps")
                                                 and isinstance(e.get(k), (int, float))))
                        for m, e in sorted(r["methods"].items())}
    return fp


def compare(a: dict, b: dict, rtol: float = 1e-3) -> str:
    """'identical', or how two fingerprints differ (verdicts exactly, bounds to rtol)."""
    if set(a) != set(b):
        return f"different points ({len(a)} vs {len(b)})"
    verdicts = bounds = 0
    worst = 0.0
    for key in a:
        for m in a[key]:
            va, vb = a[key][m], b[key].get(m)
            if vb is None or va[0] != vb[0]:
                verdicts += 1
                continue
            for x, y in zip(va[1:], vb[1:]):
                d = abs(x - y) / max(abs(x), abs(y), 1e-300)
                worst = max(worst, d)
                bounds += d > rtol
    if verdicts or bounds:
        return f"{verdicts} verdicts and {bounds} bounds differ (worst bound rel. diff {worst:.1e})"
    return f"identical verdicts, bounds within {worst:.1e} relative"


def breakdown(out: Path) -> dict:
    """Mean seconds per point per method (and the ellipsoid's solver share) from results.jsonl."""
    recs = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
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
            "startup": t_warm, "end_to_end_rate": s.computed / total, "breakdown": breakdown(out),
            "fingerprint": fingerprint(out), "tree": str(Path(sys.modules["gainsynth"].__file__).parent)}


def naive_loop(spec: GridSpec, tmp: Path) -> dict:
    from gainsynth.pipeline import flat_options, run_methods
    from gainsynth.gains import DisturbanceBound, Gains
    pts = list(spec.points())
    _warm(list(spec.methods), spec.require, spec.options)      # symbolic proofs etc. stay cached
    per: dict[str, list[float]] = {m: [] for m in spec.methods}
    # the naive baseline compiles every point afresh: no on-disk compile cache either
    _saved_cache = os.environ.get("GAINSYNTH_CACHE_DIR")
    os.environ["GAINSYNTH_CACHE_DIR"] = "off"
    t0 = time.perf_counter()
    dropped: set = set()
    for p in pts:
        dropped.update(drop_compiled_problems())
        g = Gains(*p.gains)
        d = DisturbanceBound(p.values["L"], p.values["L_dot"])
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


CONFIGS = {"inline": ("inline", 1), "process x1": ("process", 1), "process x2": ("process", 2),
           "dask x1": ("dask", 1), "dask x2": ("dask", 2)}


def _spec(points: int, methods: str) -> tuple:
    n1 = max(2, round(points ** 0.5))
    n3 = max(2, round(points / n1))
    return GridSpec.build({"k1": f"5:50:{n1}", "k3": f"0.1:5:log{n3}"}, methods), n1, n3


def _in_base(base: Path, points: int, methods: str, label: str) -> dict:
    """Run one configuration of this script in an interpreter importing the package from ``base``."""
    import subprocess
    env = dict(os.environ, PYTHONPATH=str(base), GAINSYNTH_BENCH_TREE=str(base))
    args = [sys.executable, str(Path(__file__).resolve()), "--points", str(points), "--methods", methods,
            "--one", label]
    out = subprocess.run(args, cwd=base, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=144, help="grid points (k1 x k3, about square)")
    ap.add_argument("--methods", default="all")
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--base", type=Path, default=None, help="checkout of main to run side by side")
    ap.add_argument("--repeat", type=int, default=1, help="interleaved rounds of the base/new comparison")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)       # child mode: one config, JSON out
    args = ap.parse_args(argv)
    spec, n1, n3 = _spec(args.points, args.methods)
    if args.one:
        with tempfile.TemporaryDirectory() as tmp:
            kind, workers = CONFIGS[args.one]
            r = timed_sweep(spec, args.one, kind, workers, Path(tmp))
        print(json.dumps(r))
        return
    import gainsynth
    print("command:", " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    print(f"package under test: {Path(gainsynth.__file__).parent}" + (f"; main: {args.base}" if args.base else ""))
    print(f"grid: k1 5:50:{n1} x k3 0.1:5:log{n3} = {spec.n_points} points; methods {','.join(spec.methods)}; "
          f"CPUs available: {len(os.sched_getaffinity(0))}; load average {os.getloadavg()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if not args.skip_naive:
            rows.append(naive_loop(spec, tmp))
        compared = ("inline", "process x2")
        for label in ("inline", "process x1", "process x2"):
            if args.base and label in compared:
                base_runs, new_runs = [], []
                for _ in range(args.repeat):
                    base_runs.append(_in_base(args.base, args.points, args.methods, label))
                    new_runs.append(timed_sweep(spec, label, *CONFIGS[label], tmp / f"r{len(new_runs)}"))
                for tag, runs in (("main " + label, base_runs), (label, new_runs)):
                    r = sorted(runs, key=lambda x: x["rate"])[len(runs) // 2]
                    rows.append(dict(r, label=tag))
            else:
                rows.append(timed_sweep(spec, label, *CONFIGS[label], tmp))
        if not args.skip_dask:
            rows.append(timed_sweep(spec, "dask x1", "dask", 1, tmp))
            rows.append(timed_sweep(spec, "dask x2", "dask", 2, tmp))
    base = rows[0]["rate"]
    ref = next((r for r in rows if r.get("fingerprint")), None)
    print(f"\n{'config':<18} {'pts/s':>8} {'x ' + rows[0]['label']:>14} {'sweep s':>8} {'startup s':>9} "
          f"{'e2e pts/s':>9}  per-method mean s/point")
    for r in rows:
        bd = ", ".join(f"{m} {d['seconds']:.4f}" + (f" (solver {d['solver_seconds']:.4f}, {d['n_solves']:.1f} solves)"
                                                     if "solver_seconds" in d else "")
                       for m, d in r["breakdown"].items())
        print(f"{r['label']:<18} {r['rate']:8.2f} {r['rate'] / base:14.2f} {r['seconds']:8.2f} {r['startup']:9.2f} "
              f"{r['end_to_end_rate']:9.2f}  {bd}")
        same = compare(ref["fingerprint"], r["fingerprint"]) if ref and r.get("fingerprint") else "-"
        where = f"; {r['tree']}" if r.get("tree") else ""
        print(f"{'':<18} ({r['desc']}{where}; vs {ref['label'] if ref else '-'}: {same})")
    by = {r["label"]: r for r in rows}
    if "dask x1" in by and "dask x2" in by:
        print(f"\ndask scaling: x2 / x1 = {by['dask x2']['rate'] / by['dask x1']['rate']:.2f}; results "
              f"{compare(by['dask x1']['fingerprint'], by['dask x2']['fingerprint'])}")
    for label in ("inline", "process x2"):
        if "main " + label in by and label in by:
            print(f"new / main ({label}): {by[label]['rate'] / by['main ' + label]['rate']:.2f}x; results "
                  f"{compare(by['main ' + label]['fingerprint'], by[label]['fingerprint'])}")
    print("\npts/s: after warm-up (caches built); e2e: including pool start-up and warm-up.")


if __name__ == "__main__":
    main()
