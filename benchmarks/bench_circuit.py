"""Benchmark: circuit runner vs a straightforward per-step pure-Python loop.

Both fly the same closed loop (point mass (1), STVSMC (42)-(43) per segment,
switching (73)-(74), zero-order-hold control, exact double-integrator update,
disturbance at the step midpoint) on the same circuit, record the same
histories, and must agree on every segment end point.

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
from gainsynth.circuit.surfaces import HopfSurface, LogarithmicLineSurface, VivianiSurface


def _log_term(e, c_prime, c, k_l):
    return c_prime * e + c * math.log(k_l * abs(e) + 1.0) * (1.0 if e > 0 else -1.0 if e < 0 else 0.0)


def _log_slope(e, c_prime, c, k_l):
    return c_prime + c * k_l / (k_l * abs(e) + 1.0)


def _surface(surface, e, d, tau):
    """Plain-float S and a of one surface (same equations as gainsynth.circuit.surfaces)."""
    if isinstance(surface, LogarithmicLineSurface):
        S = [d[i] + _log_term(e[i], surface.c_prime[i], surface.c[i], surface.k_l[i]) for i in range(3)]
        a = [_log_slope(e[i], surface.c_prime[i], surface.c[i], surface.k_l[i]) * d[i] for i in range(3)]
        return S, a
    if isinstance(surface, HopfSurface):
        ia, ib, iq = surface.axes
        mu, g = surface.mu, surface.gamma
        ea, eb, eq = e[ia], e[ib], e[iq]
        r2 = ea * ea + eb * eb
        S, a = [0.0] * 3, [0.0] * 3
        S[ia] = d[ia] - mu * ea - g * eb + ea * r2
        S[ib] = d[ib] + g * ea - mu * eb + eb * r2
        S[iq] = d[iq] + _log_term(eq, surface.c_prime_q, surface.c_q, surface.k_lq)
        a[ia] = (-mu + 3 * ea * ea + eb * eb) * d[ia] + (-g + 2 * ea * eb) * d[ib]
        a[ib] = (g + 2 * ea * eb) * d[ia] + (-mu + ea * ea + 3 * eb * eb) * d[ib]
        a[iq] = _log_slope(eq, surface.c_prime_q, surface.c_q, surface.k_lq) * d[iq]
        return S, a
    assert isinstance(surface, VivianiSurface)
    al, rv = surface.alpha, surface.r_v
    S = [d[0] - al * rv + 2 * al * e[2], d[1] - al * rv * math.cos(al * tau), d[2] - 2 * al * e[0]]
    a = [2 * al * d[2], al * al * rv * math.sin(al * tau), -2 * al * d[0]]
    return S, a


def python_loop_circuit(circuit, dt):
    """Per-step pure-Python simulation of ``circuit`` (modes: reset integrators,
    exponential activation, absolute/previous references).

    Returns
    -------
    tuple
        ``(ends, t, positions, controls, sliding)``: segment end points and
        the recorded histories (Python lists).
    """
    k1, k2, k3, k4 = circuit.gains
    n_act = circuit.activation_n
    dist = circuit.disturbance
    amp, om, ph, off = dist.amplitude, dist.frequency, dist.phase, dist.offset
    p = list(circuit.initial_position)
    v = list(circuit.initial_velocity)
    ts, ps, us, ss, ends = [], [], [], [], []
    ref_prev = None
    for seg in circuit.segments:
        if seg.reference_from == "absolute":
            ref = list(seg.reference)
        elif seg.reference_from == "previous":
            ref = [ref_prev[i] + seg.reference_offset[i] for i in range(3)]
        else:
            ref = [p[i] + seg.reference_offset[i] for i in range(3)]
        ref_prev = ref
        steps = max(1, math.ceil((seg.t1 - seg.t0) / dt - 1e-9))
        h = (seg.t1 - seg.t0) / steps
        Z = [0.0, 0.0, 0.0]
        for i in range(steps):
            t = seg.t0 + i * h
            tau = t - seg.t0 if seg.time_origin == "segment" else t
            e = [p[c] - ref[c] for c in range(3)]
            S, a = _surface(seg.surface, e, v, tau)
            norm = math.sqrt(S[0] ** 2 + S[1] ** 2 + S[2] ** 2)
            root = k1 / math.sqrt(norm) if norm > 0 else 0.0
            unit = k3 / norm if norm > 0 else 0.0
            w = 1.0 - math.exp(-n_act * (seg.t1 - t))
            u = [w * (-a[c] - root * S[c] - k2 * S[c] + Z[c]) for c in range(3)]
            ts.append(t)
            ps.append(tuple(p))
            us.append(tuple(u))
            ss.append(tuple(S))
            for c in range(3):
                Z[c] += h * (-unit * S[c] - k4 * S[c])
            tm = t + 0.5 * h
            for c in range(3):
                acc = u[c] + amp[c] * math.sin(om[c] * tm + ph[c]) + off[c]
                p[c] += h * v[c] + 0.5 * h * h * acc
                v[c] += h * acc
        ends.append(tuple(p))
    return ends, ts, ps, us, ss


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
    if circuit.integrators != "reset" or circuit.activation != "exponential":
        sys.exit("the pure-Python baseline implements integrators='reset', activation='exponential' only")

    started = time.perf_counter()
    run_circuit(circuit, dt=args.dt)  # compile or load numba's cache
    first_call = time.perf_counter() - started

    kernel_times = []

    def fast_run():
        run = run_circuit(circuit, dt=args.dt)
        kernel_times.append(run.elapsed)
        return run

    fast_time, result = _best_of(fast_run, args.repeats)
    loop_time, (ends, *_rest) = _best_of(lambda: python_loop_circuit(circuit, args.dt),
                                         max(1, min(args.repeats, 3)))
    agreement = max(float(np.linalg.norm(np.array(e) - s.end)) for e, s in zip(ends, result.segments))
    steps = result.t.size - 1
    command = "python " + " ".join(shlex.quote(a) for a in [sys.argv[0], *(argv or sys.argv[1:])])
    print(f"command: {command}")
    print(f"circuit {circuit.name!r}: {len(circuit.segments)} segments, {steps} steps, dt <= {args.dt:g} s")
    print(f"run_circuit [{result.options.backend}]: {fast_time * 1e3:9.2f} ms  (best of {args.repeats}; "
          f"kernel alone {min(kernel_times) * 1e3:.2f} ms; first call incl. JIT/cache load {first_call:.2f} s)")
    print(f"pure-Python per-step loop: {loop_time * 1e3:9.2f} ms  (best of {max(1, min(args.repeats, 3))})")
    print(f"speed-up: {loop_time / fast_time:.1f}x   (end points agree to {agreement:.1e} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
