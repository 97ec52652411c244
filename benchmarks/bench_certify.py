"""Warm ``certify`` latency against the sum of its Clarabel solve times; base and new side by side.

    python benchmarks/bench_certify.py [--n 15] [--rounds 5] [--base /tmp/gs-base] [--k K1 K2 K3 K4]

For each gain set, ``gainsynth.certify(k, sim=False)`` (every method: ellipsoid, finite-time,
prop1) is called once to warm the per-process caches (compiled conic data), then ``--n`` times;
the median latency is compared with the median sum over methods of the evidence's
``solver_seconds`` (the time inside Clarabel).  Goal: latency <= 2x that sum.

With ``--base`` (a checkout of main, e.g. ``git worktree add /tmp/gs-base 95bb407``) each tree
is measured in its own interpreter, in ``--rounds`` interleaved rounds (base, new, base, ...),
and the ratio of the medians is printed.  Only ellipsoid and finite-time solve anything; on the
base tree finite-time goes through CVXPY, whose solve time it does not report (counted as 0,
so the base's ratio is, if anything, flattered).  Prints the machine load.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
GAIN_SETS = [(30.0, 1.0, 0.5, 0.001), (30.0, 1.0, 3.0, 0.5), (10.0, 1.0, 2.1217622392718742, 0.1)]


def measure(n: int, k: tuple) -> dict:
    """In this interpreter: first-call time, then the medians over n warm calls."""
    import gainsynth
    t = time.perf_counter()
    gainsynth.certify(k, sim=False)
    first = time.perf_counter() - t
    lat, solv, nsol, per_method = [], [], [], {}
    verdicts = None
    for _ in range(n):
        t = time.perf_counter()
        rep = gainsynth.certify(k, sim=False)
        lat.append(time.perf_counter() - t)
        s = ns = 0.0
        for m, r in rep.results.items():
            ev = r.evidence or {}
            ss = ev.get("solver_seconds") or 0.0
            s += ss
            ns += ev.get("n_solves") or 0
            per_method.setdefault(m, []).append(ev.get("seconds") or 0.0)
        solv.append(s)
        nsol.append(ns)
        verdicts = {m: r.verdict.value for m, r in rep.results.items()}
    return {"first": first, "latency": statistics.median(lat), "solver": statistics.median(solv),
            "n_solves": statistics.median(nsol), "verdicts": verdicts,
            "per_method": {m: statistics.median(v) for m, v in per_method.items()}}


def _child(tree: Path, n: int, k: tuple) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = (f"import json, sys; sys.path.insert(0, {str(HERE / 'benchmarks')!r}); import bench_certify as B; "
            f"print(json.dumps(B.measure({n}, {tuple(k)!r})))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=15)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--base", type=Path, default=None)
    ap.add_argument("--k", type=float, nargs=4, default=None)
    args = ap.parse_args(argv)
    print("command:", " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    sets = [tuple(args.k)] if args.k else GAIN_SETS
    trees = ([("base", args.base)] if args.base else []) + [("new", HERE)]
    for k in sets:
        runs: dict = {t: [] for t, _ in trees}
        for _ in range(args.rounds):
            for t, tree in trees:
                runs[t].append(_child(tree, args.n, k))
        print(f"\nk = {k}: warm certify (all methods, sim off), medians of {args.rounds} rounds x {args.n} calls")
        med = {}
        for t, _ in trees:
            r = runs[t]
            lat = statistics.median(x["latency"] for x in r)
            sol = statistics.median(x["solver"] for x in r)
            first = statistics.median(x["first"] for x in r)
            nsol = statistics.median(x["n_solves"] for x in r)
            pm = {m: statistics.median(x["per_method"][m] for x in r) for m in r[0]["per_method"]}
            med[t] = lat
            print(f"  {t:<5} latency {lat * 1e3:7.1f} ms   Clarabel {sol * 1e3:6.1f} ms ({nsol:.0f} solves)   "
                  f"latency / Clarabel {lat / sol if sol else float('inf'):5.2f}x   first call {first * 1e3:6.0f} ms")
            print("        per method: " + ", ".join(f"{m} {v * 1e3:.1f} ms" for m, v in pm.items())
                  + f"; verdicts {r[-1]['verdicts']}")
        if args.base:
            same = runs["base"][-1]["verdicts"] == runs["new"][-1]["verdicts"]
            print(f"  speed-up base/new: {med['base'] / med['new']:.2f}x; same verdicts: {same}")


if __name__ == "__main__":
    main()
