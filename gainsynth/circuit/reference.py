"""Independent pure-Python reference integrator of a circuit (for tests and benchmarks).

It flies the same closed loop as the compiled kernel (:mod:`gainsynth.circuit._kernel`):
point mass (1), one STVSMC (42)-(43) per segment, switching (73)-(74), zero-order-hold
control, exact double-integrator update with the disturbance at the step midpoint,
explicit Euler for ``Z``.  It is written separately, per step over plain floats with
:mod:`math`: it re-derives every surface from the equations ((12), (16), (29)) instead of
calling :mod:`gainsynth.circuit.surfaces`, shares no code with the kernel, and imports
neither numba nor the kernel.  Agreement of the two is therefore a check of both.

It is slow (about 0.15-0.4 s for the paper circuit, against a few ms for the kernel) and
covers the integrator modes ``"reset"`` and ``"carry"`` (not ``"free-running"``).
"""
from __future__ import annotations

import math

from gainsynth.circuit.errors import CircuitError
from gainsynth.circuit.spec import Circuit, load_circuit
from gainsynth.circuit.surfaces import HopfSurface, LogarithmicLineSurface, VivianiSurface

__all__ = ["reference_circuit"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def _sign(e):
    return 1.0 if e > 0 else -1.0 if e < 0 else 0.0


def _log_term(e, c_prime, c, k_l):
    """(12): c' e + c ln(k_l |e| + 1) sign(e)."""
    return c_prime * e + c * math.log(k_l * abs(e) + 1.0) * _sign(e)


def _log_slope(e, c_prime, c, k_l):
    """d/de of (12)'s term."""
    return c_prime + c * k_l / (k_l * abs(e) + 1.0)


def _surface(surface, e, d, tau):
    """``S`` and the drift ``a = dS/dt - (u + xi)`` of one surface, as lists of 3 floats."""
    if isinstance(surface, LogarithmicLineSurface):
        S = [d[i] + _log_term(e[i], surface.c_prime[i], surface.c[i], surface.k_l[i]) for i in range(3)]
        a = [_log_slope(e[i], surface.c_prime[i], surface.c[i], surface.k_l[i]) * d[i] for i in range(3)]
        return S, a
    if isinstance(surface, HopfSurface):
        ia, ib = _AXIS[surface.plane[0]], _AXIS[surface.plane[1]]
        iq = 3 - ia - ib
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
    if isinstance(surface, VivianiSurface):
        al, rv = surface.alpha, surface.r_v
        if surface.xz_rotation == "printed":  # (29) as printed
            Sx = d[0] - al * rv + 2 * al * e[2]
            Sz = d[2] - 2 * al * e[0]
            ax, az = 2 * al * d[2], -2 * al * d[0]
        else:  # mirrored x-z rotation: alpha -> -alpha in the x and z rows
            Sx = d[0] + al * rv - 2 * al * e[2]
            Sz = d[2] + 2 * al * e[0]
            ax, az = -2 * al * d[2], 2 * al * d[0]
        Sy = d[1] - al * rv * math.cos(al * tau)
        ay = al * al * rv * math.sin(al * tau)
        return [Sx, Sy, Sz], [ax, ay, az]
    raise CircuitError(f"reference integrator: unknown surface {type(surface).__name__}")


def reference_circuit(circuit: Circuit | str = "paper", dt: float | None = None) -> dict:
    """Fly ``circuit`` with its own options, one plain-Python step at a time.

    Parameters
    ----------
    circuit : Circuit or str
        A circuit or a built-in name / TOML path.
    dt : float, optional
        Maximum step; default the circuit's.  Each segment takes
        ``ceil((t1 - t0)/dt)`` equal steps, like :func:`~gainsynth.circuit.run_circuit`.

    Returns
    -------
    dict
        ``ends`` (segment end points), ``references``, and the histories ``t``,
        ``positions``, ``controls``, ``sliding`` at the step starts plus the final
        instant (lists of floats / 3-tuples; the last control and sliding entries
        are the kernel's end-sample convention: the last controller at ``t1``).

    Raises
    ------
    CircuitError
        ``integrators = "free-running"`` (not covered by the reference).
    """
    flown: Circuit = load_circuit(circuit)
    if flown.integrators not in ("reset", "carry"):
        raise CircuitError(f"reference integrator: integrators {flown.integrators!r} not covered "
                           f"(only 'reset' and 'carry')")
    dt = flown.dt if dt is None else dt
    k1, k2, k3, k4 = flown.gains
    n_act = flown.activation_n
    exponential = flown.activation == "exponential"
    dist = flown.disturbance
    amp, om, ph, off = dist.amplitude, dist.frequency, dist.phase, dist.offset
    p = [float(x) for x in flown.initial_position]
    v = [float(x) for x in flown.initial_velocity]
    ts, ps, us, ss, ends, refs = [], [], [], [], [], []
    ref: list[float] = []
    Z = [0.0, 0.0, 0.0]

    def control(seg, t, ref, Z, weight_zero=False):
        tau = t - seg.t0 if seg.time_origin == "segment" else t
        e = [p[c] - ref[c] for c in range(3)]
        S, a = _surface(seg.surface, e, v, tau)
        norm = math.sqrt(S[0] ** 2 + S[1] ** 2 + S[2] ** 2)
        root = k1 / math.sqrt(norm) if norm > 0 else 0.0
        if not exponential:
            w = 1.0
        elif weight_zero:
            w = 0.0
        else:
            w = 1.0 - math.exp(-n_act * (seg.t1 - t))
        return S, [w * (-a[c] - root * S[c] - k2 * S[c] + Z[c]) for c in range(3)], norm

    for seg in flown.segments:
        if seg.reference_from == "absolute":
            ref = [float(x) for x in seg.reference]
        elif seg.reference_from == "previous":
            ref = [ref[i] + seg.reference_offset[i] for i in range(3)]
        else:
            ref = [p[i] + seg.reference_offset[i] for i in range(3)]
        refs.append(tuple(ref))
        if flown.integrators == "reset":
            Z = [0.0, 0.0, 0.0]
        steps = max(1, math.ceil((seg.t1 - seg.t0) / dt - 1e-9))
        h = (seg.t1 - seg.t0) / steps
        for i in range(steps):
            t = seg.t0 + i * h
            S, u, norm = control(seg, t, ref, Z)
            ts.append(t)
            ps.append(tuple(p))
            us.append(tuple(u))
            ss.append(tuple(S))
            unit = k3 / norm if norm > 0 else 0.0
            for c in range(3):
                Z[c] += h * (-unit * S[c] - k4 * S[c])
            tm = t + 0.5 * h
            for c in range(3):
                acc = u[c] + amp[c] * math.sin(om[c] * tm + ph[c]) + off[c]
                p[c] += h * v[c] + 0.5 * h * h * acc
                v[c] += h * acc
        ends.append(tuple(p))
    last = flown.segments[-1]
    S, u, _ = control(last, last.t1, ref, Z, weight_zero=True)
    ts.append(last.t1)
    ps.append(tuple(p))
    us.append(tuple(u))
    ss.append(tuple(S))
    return {"ends": ends, "references": refs, "t": ts, "positions": ps, "controls": us, "sliding": ss}
