"""Per-step integration kernel of the circuit, compiled with numba.

The closed loop is sequential in time (the control at step ``k`` depends on
the state at step ``k``), so it cannot be vectorised over time; it is written
as a flat scalar loop that numba compiles to machine code through
:func:`gainsynth._jit.njit` (cache in the user cache directory, never inside
the installed package).  This module imports numba: only
:func:`gainsynth.circuit.circuit.run_circuit` imports it, on first use.  The
independent pure-Python integrator that the tests and the benchmark compare
it with is :mod:`gainsynth.circuit.reference`.

Discretisation (documented in ``docs/circuit.md``): the controller is sampled
at the start of each step and held (zero-order hold); the point mass (1) is a
double integrator, so the position and velocity updates are exact for the held
control, with the disturbance taken at the step midpoint; the super-twisting
integrator ``Z`` of (43) is advanced by explicit Euler.
"""
from __future__ import annotations

import math
import time

import numpy as np

from gainsynth._jit import njit
from gainsynth import closed_loop as _closed_loop
from gainsynth.circuit import surfaces as _surfaces

__all__ = ["integrate_circuit", "warm_up", "ACTIVATION_CODES", "INTEGRATOR_CODES", "REFERENCE_CODES"]

ACTIVATION_CODES = {"exponential": 0, "step": 1}
INTEGRATOR_CODES = {"reset": 0, "carry": 1, "free-running": 2}
REFERENCE_CODES = {"absolute": 0, "previous": 1, "start": 2}


#: The super-twisting terms of (43)/(44): S' = -k1 S/||S||^(1/2) - k2 S + Z + xi and
#: Z' = -k3 S/||S|| - k4 S, the one definition shared with the simulator (closed_loop.rhs3).
#: With xi = 0, its S-part is the controller's feedback -k1 S/||S||^(1/2) - k2 S + Z.
_sta_terms = njit(_closed_loop.rhs3)
_log_term = njit(_surfaces.log_term)
_log_term_slope = njit(_surfaces.log_term_slope)
_hopf_terms = njit(_surfaces.hopf_terms)
_hopf_jacobian = njit(_surfaces.hopf_jacobian)
_viviani_terms = njit(_surfaces.viviani_terms)
_viviani_y_time_derivative = njit(_surfaces.viviani_y_time_derivative)


def _pick(axis, ia, ib, value_a, value_b, value_q):
    """Value for Cartesian ``axis`` given the plane axes ``ia``, ``ib``."""
    if axis == ia:
        return value_a
    if axis == ib:
        return value_b
    return value_q


_pick = njit(_pick)


def _surface_eval(kind, prm, e0, e1, e2, d0, d1, d2, tau):
    """Return ``(S0, S1, S2, a0, a1, a2)`` of one surface at one instant."""
    if kind == 0:  # logarithmic line (12)
        S0 = d0 + _log_term(e0, prm[0], prm[3], prm[6])
        S1 = d1 + _log_term(e1, prm[1], prm[4], prm[7])
        S2 = d2 + _log_term(e2, prm[2], prm[5], prm[8])
        a0 = _log_term_slope(e0, prm[0], prm[3], prm[6]) * d0
        a1 = _log_term_slope(e1, prm[1], prm[4], prm[7]) * d1
        a2 = _log_term_slope(e2, prm[2], prm[5], prm[8]) * d2
        return S0, S1, S2, a0, a1, a2
    if kind == 1:  # Hopf (16)
        mu, gamma, cq_prime, cq, klq = prm[0], prm[1], prm[2], prm[3], prm[4]
        ia, ib, iq = int(prm[5]), int(prm[6]), int(prm[7])
        e = (e0, e1, e2)
        d = (d0, d1, d2)
        ea, eb, eq = e[ia], e[ib], e[iq]
        da, db, dq = d[ia], d[ib], d[iq]
        ha, hb = _hopf_terms(ea, eb, mu, gamma)
        jaa, jab, jba, jbb = _hopf_jacobian(ea, eb, mu, gamma)
        Sa, Sb = da + ha, db + hb
        Sq = dq + _log_term(eq, cq_prime, cq, klq)
        aa = jaa * da + jab * db
        ab = jba * da + jbb * db
        aq = _log_term_slope(eq, cq_prime, cq, klq) * dq
        return (_pick(0, ia, ib, Sa, Sb, Sq), _pick(1, ia, ib, Sa, Sb, Sq),
                _pick(2, ia, ib, Sa, Sb, Sq), _pick(0, ia, ib, aa, ab, aq),
                _pick(1, ia, ib, aa, ab, aq), _pick(2, ia, ib, aa, ab, aq))
    # Viviani's window (29); prm[2] = +1 as printed, -1 with the x-z rotation mirrored
    alpha, r_v, xz_sign = prm[0], prm[1], prm[2]
    hx, hy, hz = _viviani_terms(e0, e2, tau, alpha, r_v, xz_sign)
    return (d0 + hx, d1 + hy, d2 + hz, 2.0 * xz_sign * alpha * d2,
            _viviani_y_time_derivative(tau, alpha, r_v), -2.0 * xz_sign * alpha * d0)


_surface_eval_impl = njit(_surface_eval)


def _integrate(kinds, params, ref_rule, refs_in, offsets, t0s, t1s, nsteps,
               time_from_segment, p0, v0, gains, activation_code, activation_n, integrator_mode,
               d_amp, d_omega, d_phase, d_offset,
               out_t, out_p, out_v, out_e, out_u, out_s, out_z, out_seg, refs_out):
    nseg = kinds.shape[0]
    same_wave_1 = d_amp[1] == d_amp[0] and d_omega[1] == d_omega[0] and d_phase[1] == d_phase[0]
    same_wave_2 = d_amp[2] == d_amp[0] and d_omega[2] == d_omega[0] and d_phase[2] == d_phase[0]
    k1, k2, k3, k4 = gains[0], gains[1], gains[2], gains[3]
    Z = np.zeros((nseg, 3))
    known = np.zeros(nseg, dtype=np.bool_)
    for m in range(nseg):  # references known before the flight
        if ref_rule[m] == 0:
            for c in range(3):
                refs_out[m, c] = refs_in[m, c]
            known[m] = True
        elif ref_rule[m] == 1 and m > 0 and known[m - 1]:
            for c in range(3):
                refs_out[m, c] = refs_out[m - 1, c] + offsets[m, c]
            known[m] = True
    px, py, pz = p0[0], p0[1], p0[2]
    vx, vy, vz = v0[0], v0[1], v0[2]
    k = 0
    m = 0
    for m in range(nseg):
        if not known[m]:  # anchored at the vehicle position when switched on
            for c in range(3):
                base = (px, py, pz)[c] if ref_rule[m] == 2 else refs_out[m - 1, c]
                refs_out[m, c] = base + offsets[m, c]
            known[m] = True
            j = m + 1
            while j < nseg and ref_rule[j] == 1 and not known[j]:
                for c in range(3):
                    refs_out[j, c] = refs_out[j - 1, c] + offsets[j, c]
                known[j] = True
                j += 1
        if integrator_mode == 1 and m > 0:
            for c in range(3):
                Z[m, c] = Z[m - 1, c]
        t0, t1 = t0s[m], t1s[m]
        h = (t1 - t0) / nsteps[m]
        rx, ry, rz = refs_out[m, 0], refs_out[m, 1], refs_out[m, 2]
        # g_m(t) = exp(-n (t1 - t)) of (74), advanced by a constant factor per step
        use_recurrence = activation_n * h < 50.0
        fade = math.exp(-activation_n * (t1 - t0))
        fade_growth = math.exp(activation_n * h) if use_recurrence else 1.0
        for i in range(nsteps[m]):
            t = t0 + i * h
            tau = t - t0 if time_from_segment[m] else t
            ex, ey, ez = px - rx, py - ry, pz - rz
            S0, S1, S2, a0, a1, a2 = _surface_eval_impl(kinds[m], params[m], ex, ey, ez, vx, vy, vz, tau)
            f0, f1, f2, dz0, dz1, dz2 = _sta_terms(k1, k2, k3, k4, S0, S1, S2, Z[m, 0], Z[m, 1], Z[m, 2],
                                                  0.0, 0.0, 0.0)
            if activation_code == 0:
                if not use_recurrence or fade < 1e-250:  # exact value where the product underflows
                    fade = math.exp(-activation_n * (t1 - t))
                weight = 1.0 - fade
                if use_recurrence:
                    fade *= fade_growth
            else:
                weight = 1.0
            u0 = weight * (-a0 + f0)
            u1 = weight * (-a1 + f1)
            u2 = weight * (-a2 + f2)
            out_t[k] = t
            out_seg[k] = m
            out_p[k, 0], out_p[k, 1], out_p[k, 2] = px, py, pz
            out_v[k, 0], out_v[k, 1], out_v[k, 2] = vx, vy, vz
            out_e[k, 0], out_e[k, 1], out_e[k, 2] = ex, ey, ez
            out_s[k, 0], out_s[k, 1], out_s[k, 2] = S0, S1, S2
            out_u[k, 0], out_u[k, 1], out_u[k, 2] = u0, u1, u2
            out_z[k, 0], out_z[k, 1], out_z[k, 2] = Z[m, 0], Z[m, 1], Z[m, 2]
            Z[m, 0] += h * dz0
            Z[m, 1] += h * dz1
            Z[m, 2] += h * dz2
            if integrator_mode == 2:  # every other controller integrates its own surface
                for j in range(nseg):
                    if j == m or not known[j]:
                        continue
                    tau_j = t - t0s[j] if time_from_segment[j] else t
                    T0, T1, T2, _, _, _ = _surface_eval_impl(kinds[j], params[j], px - refs_out[j, 0],
                                                       py - refs_out[j, 1], pz - refs_out[j, 2],
                                                       vx, vy, vz, tau_j)
                    _, _, _, dzj0, dzj1, dzj2 = _sta_terms(k1, k2, k3, k4, T0, T1, T2, 0.0, 0.0, 0.0,
                                                           0.0, 0.0, 0.0)
                    Z[j, 0] += h * dzj0
                    Z[j, 1] += h * dzj1
                    Z[j, 2] += h * dzj2
            tm = t + 0.5 * h
            xi0 = d_amp[0] * math.sin(d_omega[0] * tm + d_phase[0]) if d_amp[0] != 0.0 else 0.0
            if same_wave_1:  # the paper's disturbance is the same sine on every axis
                xi1 = xi0
            else:
                xi1 = d_amp[1] * math.sin(d_omega[1] * tm + d_phase[1]) if d_amp[1] != 0.0 else 0.0
            if same_wave_2:
                xi2 = xi0
            else:
                xi2 = d_amp[2] * math.sin(d_omega[2] * tm + d_phase[2]) if d_amp[2] != 0.0 else 0.0
            ax = u0 + xi0 + d_offset[0]
            ay = u1 + xi1 + d_offset[1]
            az = u2 + xi2 + d_offset[2]
            px += h * vx + 0.5 * h * h * ax
            py += h * vy + 0.5 * h * h * ay
            pz += h * vz + 0.5 * h * h * az
            vx += h * ax
            vy += h * ay
            vz += h * az
            k += 1
    # final sample at the end of the last segment (its controller's weight is 0 there)
    m = nseg - 1
    t = t1s[m]
    tau = t - t0s[m] if time_from_segment[m] else t
    ex, ey, ez = px - refs_out[m, 0], py - refs_out[m, 1], pz - refs_out[m, 2]
    S0, S1, S2, a0, a1, a2 = _surface_eval_impl(kinds[m], params[m], ex, ey, ez, vx, vy, vz, tau)
    f0, f1, f2, _, _, _ = _sta_terms(k1, k2, k3, k4, S0, S1, S2, Z[m, 0], Z[m, 1], Z[m, 2], 0.0, 0.0, 0.0)
    weight = 0.0 if activation_code == 0 else 1.0
    out_t[k] = t
    out_seg[k] = m
    out_p[k, 0], out_p[k, 1], out_p[k, 2] = px, py, pz
    out_v[k, 0], out_v[k, 1], out_v[k, 2] = vx, vy, vz
    out_e[k, 0], out_e[k, 1], out_e[k, 2] = ex, ey, ez
    out_s[k, 0], out_s[k, 1], out_s[k, 2] = S0, S1, S2
    out_u[k, 0] = weight * (-a0 + f0)
    out_u[k, 1] = weight * (-a1 + f1)
    out_u[k, 2] = weight * (-a2 + f2)
    out_z[k, 0], out_z[k, 1], out_z[k, 2] = Z[m, 0], Z[m, 1], Z[m, 2]


_integrate_jit = njit(_integrate)


_warmed_up = False


def warm_up():
    """Compile (or load from numba's cache) the kernel with a one-step circuit.

    Called before timing so that :attr:`CircuitResult.elapsed` measures the
    integration only.  Returns the seconds spent (0 after the first call).
    """
    global _warmed_up
    if _warmed_up:
        return 0.0
    started = time.perf_counter()
    one = np.ones(1)
    f3 = np.zeros((1, 3))
    _integrate_jit(np.zeros(1, np.int64), np.ones((1, _surfaces.PARAMETER_LENGTH)),
                   np.zeros(1, np.int64), f3.copy(), f3.copy(), np.zeros(1), one.copy(),
                   np.ones(1, np.int64), np.ones(1, np.int64), np.zeros(3), np.zeros(3),
                   np.ones(4), 0, 1.0, 0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                   np.zeros(2), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)),
                   np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2, np.int64),
                   f3.copy())
    _warmed_up = True
    return time.perf_counter() - started


def integrate_circuit(*args):
    """Run the compiled kernel.

    Parameters
    ----------
    *args
        See ``gainsynth.circuit.circuit.run_circuit``; the output arrays (the last
        nine arguments) are filled in place.
    """
    _integrate_jit(*args)
