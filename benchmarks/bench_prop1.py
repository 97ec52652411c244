"""Time one Proposition 1 build + analysis + solve: reduced vs full, cached vs fresh.

Run:  python benchmarks/bench_prop1.py [--repeat N]
Prints one table, all rows measured in the same run (ratios are what to compare on a noisy machine).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

from gainsynth import patterns, symbolic
from gainsynth.families.prop1 import lmi as prop1
from gainsynth.families.prop1 import symbolic as prop1_symbolic
from gainsynth.gains import PAPER_L, Gains


def clear_caches() -> None:
    """Forget the per-process caches (the on-disk proof cache too: GAINSYNTH_CACHE_DIR=off to skip it)."""
    for f in (symbolic.paper_decomposition, prop1_symbolic.symbolic_system, prop1_symbolic.structural_proof):
        f.cache_clear()


def one_run(reduced: bool, fresh: bool, solver: str) -> dict:
    if fresh:
        clear_caches()
    g = Gains(30, 1, 0.5, 0.001)
    t0 = time.perf_counter()
    data = prop1.Prop1Data(g, 1.0, 1.0, PAPER_L)
    patterns.numeric_patterns(g.as_tuple())
    t1 = time.perf_counter()
    proof = prop1_symbolic.structural_proof()
    w = prop1.witness(g, 1.0)
    t2 = time.perf_counter()
    prop1.solve_prop1(data, solver=solver, reduced=reduced, witness=w)
    t3 = time.perf_counter()
    assert proof.infeasible and w.A1v_is_zero
    return {"build": t1 - t0, "analysis": t2 - t1, "solve": t3 - t2, "total": t3 - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--solver", default="SCS")
    a = ap.parse_args()
    rows = []
    for fresh in (True, False):
        for reduced in (True, False):
            one_run(reduced, False, a.solver)  # warm imports
            runs = [one_run(reduced, fresh, a.solver) for _ in range(a.repeat)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            rows.append(("fresh" if fresh else "cached", "reduced 12x12" if reduced else "full 36x36", med))
    base = rows[0][2]["total"]
    print(f"command: python benchmarks/bench_prop1.py --repeat {a.repeat} --solver {a.solver}")
    print(f"{'caches':<8} {'form':<14} {'build ms':>9} {'analysis ms':>12} {'solve ms':>9} {'total ms':>9} {'vs fresh-reduced':>17}")
    for c, f, m in rows:
        print(f"{c:<8} {f:<14} {1e3*m['build']:9.1f} {1e3*m['analysis']:12.1f} {1e3*m['solve']:9.1f} "
              f"{1e3*m['total']:9.1f} {base/m['total']:16.1f}x")


if __name__ == "__main__":
    sys.exit(main())
