"""Benchmark: batched sliding simulation (state-steps/s) vs a naive per-step Python loop.

Run::

    python benchmarks/bench_sliding.py [n_runs] [t_final]

A *state-step* is one run advanced by one integration step.  Three implementations of the same
implicit step are timed side by side on the paper's gains:

* ``numba``  — compiled batch, parallel over runs (the default backend);
* ``numpy``  — the same batch vectorised over runs per step (reference backend);
* ``naive``  — one state, a Python ``for`` loop calling NumPy per step.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

from gainsynth.gains import PAPER_GAINS, PAPER_L, Gains
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation import sliding as sl


def main(argv: list[str]) -> None:
    n_runs = int(argv[1]) if len(argv) > 1 else 256
    t_final = float(argv[2]) if len(argv) > 2 else 20.0
    dt = sl.DEFAULT_DT
    gains = Gains(*PAPER_GAINS)
    rng = np.random.default_rng(0)
    S0 = rng.normal(size=(n_runs, 3)) * 0.05
    Z0 = rng.normal(size=(n_runs, 3)) * 0.5
    paper = dist.paper_sinusoid(PAPER_L)
    mix = dist.library(PAPER_L, quick=True)

    sl.warmup()
    rows = []
    for label, ds in (("paper sinusoid", [paper]), (f"library mix ({len(mix)} kinds)", mix)):
        S = np.repeat(S0[: max(1, n_runs // len(ds))], len(ds), axis=0)[:n_runs]
        Z = np.repeat(Z0[: max(1, n_runs // len(ds))], len(ds), axis=0)[:n_runs]
        per = max(1, S.shape[0] // len(ds))
        best = np.inf
        for _ in range(3):
            r = sl.simulate(gains, ds, S[:per], Z[:per], t_final=t_final, dt=dt, backend="numba")
            best = min(best, r.wall_time)
        rows.append((f"numba  batch, {label}", r.state_steps, best))
    # numpy backend: same batch, shorter horizon (it is slow per step)
    t_np = min(t_final, 1.0)
    r = sl.simulate(gains, [paper], S0, Z0, t_final=t_np, dt=dt, backend="numpy")
    rows.append(("numpy  batch, paper sinusoid", r.state_steps, r.wall_time))
    # naive loop: one state
    t_naive = min(t_final, 1.0)
    t0 = time.perf_counter()
    sl.naive_step_loop(gains, paper, S0[0], Z0[0], t_final=t_naive, dt=dt)
    naive_wall = time.perf_counter() - t0
    rows.append(("naive  loop, one state, paper sinusoid", int(round(t_naive / dt)), naive_wall))

    cmd = "python " + " ".join(argv)
    print(f"# command: {cmd}")
    import numba
    print(f"# cpus: {os.cpu_count()}, numba threads: {numba.get_num_threads()}, "
          f"runs: {n_runs}, dt: {dt:g}, t_final: {t_final:g}")
    print(f"{'implementation':45s} {'state-steps':>12s} {'wall [s]':>9s} {'state-steps/s':>14s}")
    rates = []
    for name, steps, wall in rows:
        rates.append(steps / wall)
        print(f"{name:45s} {steps:12d} {wall:9.3f} {steps / wall:14.3e}")
    print(f"ratio numba batch (paper) / naive loop: {rates[0] / rates[-1]:.0f}x")
    print(f"ratio numba batch (paper) / numpy batch: {rates[0] / rates[2]:.0f}x")
    print(f"target 2e7 state-steps/s: {'met' if rates[0] >= 2e7 else 'NOT met'} (paper), "
          f"{'met' if rates[1] >= 2e7 else 'NOT met'} (mix)")


if __name__ == "__main__":
    main(sys.argv)
