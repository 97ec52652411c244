"""Benchmark: circuit runner vs a straightforward per-step pure-Python loop.

Both fly the same closed loop (point mass (1), STVSMC (42)-(43) per segment,
switching (73)-(74), zero-order-hold control, exact double-integrator update,
disturbance at the step midpoint) on the same circuit, record the same
histories, and must agree on every segment end point.  The per-step loop is
``gainsynth.circuit.reference.reference_circuit``, the independent pure-Python
integrator the tests also compare the compiled kernel with.

Run::

    python benchmarks/bench_circuit.py [--circuit paper] [--dt 0.001] [--repeats 5]
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
import time

import numpy as np

from gainsynth.circuit import load_circuit, run_circuit
from gainsynth.circuit.reference import reference_circuit


def _best_of(function, repeats):
    best = math.inf
    value = None
    for _ in range(repeats):
        started = time.perf_counter()
        value = function()
        best = min(best, time.perf_counter() - started)
    return best, value


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--circuit", default="paper")
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    circuit = load_circuit(args.circuit)
    if circuit.integrators == "free-running":
        sys.exit("the pure-Python reference covers integrators 'reset' and 'carry' only")

    started = time.perf_counter()
    run_circuit(circuit, dt=args.dt)  # compile or load numba's cache
    first_call = time.perf_counter() - started

    kernel_times = []

    def fast_run():
        run = run_circuit(circuit, dt=args.dt)
        kernel_times.append(run.elapsed)
        return run

    fast_time, result = _best_of(fast_run, args.repeats)
    loop_time, reference = _best_of(lambda: reference_circuit(circuit, args.dt),
                                    max(1, min(args.repeats, 3)))
    ends = reference["ends"]
    agreement = max(float(np.linalg.norm(np.array(e) - s.end)) for e, s in zip(ends, result.segments, strict=True))
    steps = result.t.size - 1
    command = "python " + " ".join(shlex.quote(a) for a in [sys.argv[0], *(argv or sys.argv[1:])])
    print(f"command: {command}")
    print(f"circuit {circuit.name!r}: {len(circuit.segments)} segments, {steps} steps, dt <= {args.dt:g} s")
    print(f"run_circuit [numba]: {fast_time * 1e3:9.2f} ms  (best of {args.repeats}; "
          f"kernel alone {min(kernel_times) * 1e3:.2f} ms; first call incl. JIT/cache load {first_call:.2f} s)")
    print(f"pure-Python per-step loop: {loop_time * 1e3:9.2f} ms  (best of {max(1, min(args.repeats, 3))})")
    print(f"speed-up: {loop_time / fast_time:.1f}x   (end points agree to {agreement:.1e} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
