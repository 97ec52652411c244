"""The implicit step of the closed loop (44), shared by the compiled kernel and the NumPy batch.

Backward Euler for the gain terms with the disturbance explicit (see
:mod:`gainsynth.simulation.sliding`): with w = S + h (Z + xi), a = 1 + h k2 + h^2 k4,
b = h k1, c = h^2 k3,

* ||w|| > c (:func:`moving_step`): u = w/||w||, q = r+^(1/2) = 2e/(b + (b^2 + 4 a e)^(1/2))
  with e = ||w|| - c, S+ = q^2 u and Z+ = Z - h (k3 u + k4 S+);
* ||w|| <= c (:func:`sliding_step`): S+ = 0 exactly and Z+ = Z - w/h (the state slides).

Each case is written once; :func:`implicit_step` (scalars, compiled into the kernel) branches
between them, :func:`implicit_step_batch` (NumPy arrays) selects elementwise.  An independent
per-step transcription, :func:`gainsynth.simulation.sliding.naive_step_loop`, is the tests'
oracle.  This module must not import numba.
"""
from __future__ import annotations

import numpy as np

from gainsynth.simulation.scalar import select

__all__ = ["step_w", "moving_step", "sliding_step", "implicit_step", "implicit_step_batch",
           "KERNEL_FUNCTIONS"]


def step_w(h, s0, s1, s2, z0, z1, z2, x0, x1, x2):
    """w = S + h (Z + xi) and ||w||."""
    w0 = s0 + h * (z0 + x0)
    w1 = s1 + h * (z1 + x1)
    w2 = s2 + h * (z2 + x2)
    return w0, w1, w2, np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)


def moving_step(a, b, c, h, k3, k4, z0, z1, z2, w0, w1, w2, nw):
    """(S+, Z+) when ||w|| > c (``e`` is clipped at 0 so other inputs stay finite)."""
    e = np.maximum(nw - c, 0.0)
    q = 2.0 * e / (b + np.sqrt(b * b + 4.0 * a * e))
    rr = q * q
    u0, u1, u2 = w0 / nw, w1 / nw, w2 / nw
    n0, n1, n2 = rr * u0, rr * u1, rr * u2
    return (n0, n1, n2, z0 - h * (k3 * u0 + k4 * n0), z1 - h * (k3 * u1 + k4 * n1),
            z2 - h * (k3 * u2 + k4 * n2))


def sliding_step(inv_h, z0, z1, z2, w0, w1, w2):
    """(S+, Z+) when ||w|| <= c: S+ = 0, Z+ = Z - w/h."""
    return 0.0, 0.0, 0.0, z0 - w0 * inv_h, z1 - w1 * inv_h, z2 - w2 * inv_h


def implicit_step(a, b, c, h, inv_h, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2):
    """One implicit step on scalars: returns ``(s0, s1, s2, z0, z1, z2)`` at t + h.

    Parameters
    ----------
    a, b, c : float
        1 + h k2 + h^2 k4, h k1, h^2 k3.
    h, inv_h : float
        Step and its inverse.
    k3, k4 : float
        Gains of the Z equation.
    s0, s1, s2, z0, z1, z2, x0, x1, x2 : float
        S, Z at t and xi at t + h.

    Returns
    -------
    tuple of 6 floats
    """
    w0, w1, w2, nw = step_w(h, s0, s1, s2, z0, z1, z2, x0, x1, x2)
    if nw > c:
        return moving_step(a, b, c, h, k3, k4, z0, z1, z2, w0, w1, w2, nw)
    return sliding_step(inv_h, z0, z1, z2, w0, w1, w2)


def implicit_step_batch(a, b, c, h, inv_h, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2):
    """:func:`implicit_step` on arrays of components (both cases evaluated, then selected)."""
    w0, w1, w2, nw = step_w(h, s0, s1, s2, z0, z1, z2, x0, x1, x2)
    moving = nw > c
    with np.errstate(invalid="ignore", divide="ignore"):
        m = moving_step(a, b, c, h, k3, k4, z0, z1, z2, w0, w1, w2, nw)
    sl = sliding_step(inv_h, z0, z1, z2, w0, w1, w2)
    return tuple(select(moving, mi, si) for mi, si in zip(m, sl, strict=True))


#: Plain functions of this module that compiled kernels call.
KERNEL_FUNCTIONS = (step_w, moving_step, sliding_step, implicit_step)
