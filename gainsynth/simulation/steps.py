"""The implicit step of the closed loop (44), shared by the compiled kernel and the NumPy batch.

Backward Euler for the gain terms with the disturbance explicit (see
:mod:`gainsynth.simulation.sliding`): with w = S + h (Z + xi), a = 1 + h k2 + h^2 k4,
b = h k1, c = h^2 k3,

* ||w|| > c: u = w/||w||, q = r+^(1/2) = 2e/(b + (b^2 + 4 a e)^(1/2)) with e = ||w|| - c,
  S+ = q^2 u and Z+ = Z - h (k3 u + k4 S+);
* ||w|| <= c: S+ = 0 exactly and Z+ = Z - w/h (the state slides).

Written once, branch-free on components (the two cases are blended with an exact 0/1 mask),
so it runs on NumPy arrays and compiles with numba unchanged.  An independent per-step
transcription, :func:`gainsynth.simulation.sliding.naive_step_loop`, is the tests' oracle.
This module must not import numba.
"""
from __future__ import annotations

import numpy as np

__all__ = ["implicit_step", "KERNEL_FUNCTIONS"]


def implicit_step(a, b, c, h, inv_h, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2):
    """One implicit step: returns ``(s0, s1, s2, z0, z1, z2)`` at t + h.

    Parameters
    ----------
    a, b, c : float
        1 + h k2 + h^2 k4, h k1, h^2 k3.
    h, inv_h : float
        Step and its inverse.
    k3, k4 : float
        Gains of the Z equation.
    s0, s1, s2, z0, z1, z2, x0, x1, x2 : float or ndarray
        S, Z at t and xi at t + h (components).

    Returns
    -------
    tuple of 6 floats or ndarrays
    """
    w0 = s0 + h * (z0 + x0)
    w1 = s1 + h * (z1 + x1)
    w2 = s2 + h * (z2 + x2)
    nw = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    moving = nw > c
    slides = 1.0 - moving
    e = (nw - c) * moving
    q = 2.0 * e / (b + np.sqrt(b * b + 4.0 * a * e))
    rr = q * q
    nw_safe = nw + slides
    u0, u1, u2 = w0 / nw_safe, w1 / nw_safe, w2 / nw_safe
    n0, n1, n2 = rr * u0, rr * u1, rr * u2
    return (n0, n1, n2,
            (z0 - h * (k3 * u0 + k4 * n0)) * moving + (z0 - w0 * inv_h) * slides,
            (z1 - h * (k3 * u1 + k4 * n1)) * moving + (z1 - w1 * inv_h) * slides,
            (z2 - h * (k3 * u2 + k4 * n2)) * moving + (z2 - w2 * inv_h) * slides)


#: Plain functions of this module that compiled kernels call.
KERNEL_FUNCTIONS = (implicit_step,)
