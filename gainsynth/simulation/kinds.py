"""The disturbance kinds of :mod:`gainsynth.simulation.disturbances`: layout and formulas.

Every disturbance is an integer *kind* plus a parameter vector ``p`` of length
:data:`NPARAM`; ``p[o + L_BOUND]`` is the norm bound L and the named offsets below locate the
other parameters (``o`` is 0, or :data:`INNER` for the inner law of a rate-limited one).

Each kind is written once, here, as a plain function of scalar components built from NumPy
functions, with selections through :func:`gainsynth.simulation.scalar.select` instead of
``if``.  The same source therefore serves

* NumPy, batched: ``p`` is then indexed on its first axis (a ``(NPARAM, ...)`` array) and the
  components are arrays (:func:`gainsynth.simulation.disturbances.evaluate`);
* the compiled integrator, which compiles these functions with numba
  (:mod:`gainsynth.simulation._kernels`).

Conventions of every ``xi_*`` function: ``p`` is the parameter vector (indexed on its first
axis), ``o`` the offset of this law's parameters in it, ``t`` the time and ``s0, s1, s2``,
``z0, z1, z2`` the components of S and Z (only those the kind depends on are arguments); each
returns the three components of xi.  This module must not import numba (the package imports
it at start-up).
"""
from __future__ import annotations

import numpy as np

from gainsynth.simulation.lyapunov import grad_S_V_times_sqrt_r
from gainsynth.simulation.scalar import select

__all__ = [
    "ZERO", "SINE", "SQUARE", "ROTATE", "RANDOM", "AGAINST_Z", "ALONG_S", "GRAD_V", "MIXED",
    "RATE_LIMITED", "NPARAM", "INNER", "KIND_NAMES", "FEEDBACK_KINDS", "L_BOUND",
    "SINE_AMPLITUDE", "SINE_OMEGA", "SINE_PHASE", "SQUARE_PERIOD", "SQUARE_PHASE",
    "SQUARE_DIR1", "SQUARE_DIR2", "SQUARE_DUTY", "ROTATE_OMEGA", "ROTATE_PHASE", "ROTATE_E1",
    "ROTATE_E2", "RANDOM_DWELL", "RANDOM_SEED", "FALLBACK", "GRAD_V_P", "GRAD_V_FALLBACK",
    "MIXED_CS", "MIXED_CZ", "MIXED_CD", "MIXED_DIR", "RATE_LIMIT", "RATE_INNER_KIND",
    "unit3", "splitmix64", "random_sphere_point", "random_unit_vector", "xi_sine", "xi_square", "xi_rotate",
    "xi_random", "xi_against_Z", "xi_along_S", "xi_grad_V", "xi_mixed", "xi_of_kind",
    "rate_limited_step", "KERNEL_FUNCTIONS",
]

# --------------------------------------------------------------------------------------
# kinds and parameter layout
# --------------------------------------------------------------------------------------
ZERO, SINE, SQUARE, ROTATE, RANDOM, AGAINST_Z, ALONG_S, GRAD_V, MIXED, RATE_LIMITED = range(10)
#: Length of every parameter vector.
NPARAM = 24
#: Offset of the inner disturbance's parameters in a RATE_LIMITED spec.
INNER = 12
KIND_NAMES = {
    ZERO: "zero", SINE: "sine", SQUARE: "square", ROTATE: "rotate", RANDOM: "random",
    AGAINST_Z: "against-Z", ALONG_S: "along-S", GRAD_V: "grad-V", MIXED: "mixed",
    RATE_LIMITED: "rate-limited",
}
#: Kinds whose value depends on the state (S, Z) rather than only on t.
FEEDBACK_KINDS = frozenset({AGAINST_Z, ALONG_S, GRAD_V, MIXED})

#: Every kind: the norm bound L.
L_BOUND = 0
#: SINE: amplitudes (3), angular frequencies (3), phases (3).
SINE_AMPLITUDE, SINE_OMEGA, SINE_PHASE = 1, 4, 7
#: SQUARE: period, phase (in periods), first direction (3), second direction (3), duty.
SQUARE_PERIOD, SQUARE_PHASE, SQUARE_DIR1, SQUARE_DIR2, SQUARE_DUTY = 1, 2, 3, 6, 9
#: ROTATE: angular frequency, phase, orthonormal plane vectors e1 (3), e2 (3).
ROTATE_OMEGA, ROTATE_PHASE, ROTATE_E1, ROTATE_E2 = 1, 2, 3, 6
#: RANDOM: dwell time, seed.
RANDOM_DWELL, RANDOM_SEED = 1, 2
#: AGAINST_Z, ALONG_S: fallback direction (3) where the state vector is 0.
FALLBACK = 1
#: GRAD_V: (p11, p12, p13, p22, p23, p33), fallback direction (3).
GRAD_V_P, GRAD_V_FALLBACK = 1, 7
#: MIXED: weights c_s, c_z, c_d and the constant direction d (3).
MIXED_CS, MIXED_CZ, MIXED_CD, MIXED_DIR = 1, 2, 3, 4
#: RATE_LIMITED: the rate bound L_dot and the inner kind (its parameters start at INNER).
RATE_LIMIT, RATE_INNER_KIND = 1, 2

_TWO_PI = 2.0 * np.pi
_INV_2_53 = 1.0 / 9007199254740992.0


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------
def unit3(x0, x1, x2, f0, f1, f2):
    """x/||x||, or the fallback f where x = 0."""
    n = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    nonzero = n > 0.0
    n_safe = select(nonzero, n, 1.0)
    return (select(nonzero, x0 / n_safe, f0), select(nonzero, x1 / n_safe, f1),
            select(nonzero, x2 / n_safe, f2))


def splitmix64(x):
    """Counter-based hash (SplitMix64 finaliser) on uint64 (wrap-around intended).

    NumPy callers should silence overflow warnings (``np.errstate(over="ignore")``).
    """
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def random_sphere_point(seed, segment):
    """(rho, phi, z) of a pseudo-random point, uniform on the unit sphere, for integer-valued
    (seed, segment): the point is (rho cos phi, rho sin phi, z)."""
    key = np.uint64(np.int64(seed)) * np.uint64(0x100000001B3) + np.uint64(np.int64(segment))
    h1 = splitmix64(key)
    h2 = splitmix64(h1)
    u1 = np.float64(h1 >> np.uint64(11)) * _INV_2_53
    u2 = np.float64(h2 >> np.uint64(11)) * _INV_2_53
    zc = 2.0 * u1 - 1.0
    return np.sqrt(np.maximum(0.0, 1.0 - zc * zc)), _TWO_PI * u2, zc


def random_unit_vector(seed, segment):
    """The unit vector of :func:`random_sphere_point`."""
    rho, phi, zc = random_sphere_point(seed, segment)
    return rho * np.cos(phi), rho * np.sin(phi), zc


# --------------------------------------------------------------------------------------
# the kinds
# --------------------------------------------------------------------------------------
def xi_sine(p, o, t):
    """xi_i = A_i sin(omega_i t + phase_i)."""
    a, w, ph = o + SINE_AMPLITUDE, o + SINE_OMEGA, o + SINE_PHASE
    return (p[a] * np.sin(p[w] * t + p[ph]), p[a + 1] * np.sin(p[w + 1] * t + p[ph + 1]),
            p[a + 2] * np.sin(p[w + 2] * t + p[ph + 2]))


def xi_square(p, o, t):
    """L d1 during the first ``duty`` fraction of each period, L d2 otherwise."""
    L = p[o + L_BOUND]
    x = t / p[o + SQUARE_PERIOD] + p[o + SQUARE_PHASE]
    first = (x - np.floor(x)) < p[o + SQUARE_DUTY]
    d1, d2 = o + SQUARE_DIR1, o + SQUARE_DIR2
    return (L * select(first, p[d1], p[d2]), L * select(first, p[d1 + 1], p[d2 + 1]),
            L * select(first, p[d1 + 2], p[d2 + 2]))


def xi_rotate(p, o, t):
    """L (cos(omega t + phase) e1 + sin(omega t + phase) e2)."""
    L = p[o + L_BOUND]
    th = p[o + ROTATE_OMEGA] * t + p[o + ROTATE_PHASE]
    c = np.cos(th)
    s = np.sin(th)
    e1, e2 = o + ROTATE_E1, o + ROTATE_E2
    return (L * (c * p[e1] + s * p[e2]), L * (c * p[e1 + 1] + s * p[e2 + 1]),
            L * (c * p[e1 + 2] + s * p[e2 + 2]))


def xi_random(p, o, t):
    """Norm L, direction :func:`random_unit_vector` (seed, floor(t/dwell))."""
    L = p[o + L_BOUND]
    rho, phi, zc = random_sphere_point(p[o + RANDOM_SEED], np.floor(t / p[o + RANDOM_DWELL]))
    return L * rho * np.cos(phi), L * rho * np.sin(phi), L * zc


def xi_against_Z(p, o, z0, z1, z2):
    """-L Z/||Z|| (fallback direction at Z = 0)."""
    L = p[o + L_BOUND]
    f = o + FALLBACK
    u0, u1, u2 = unit3(z0, z1, z2, -p[f], -p[f + 1], -p[f + 2])
    return -L * u0, -L * u1, -L * u2


def xi_along_S(p, o, s0, s1, s2):
    """+L S/||S|| (fallback direction at S = 0)."""
    L = p[o + L_BOUND]
    f = o + FALLBACK
    u0, u1, u2 = unit3(s0, s1, s2, p[f], p[f + 1], p[f + 2])
    return L * u0, L * u1, L * u2


def xi_grad_V(p, o, s0, s1, s2, z0, z1, z2):
    """L grad_S V/||grad_S V||: pointwise maximiser of dV/dt (fallback direction at S = 0)."""
    L = p[o + L_BOUND]
    f = o + GRAD_V_FALLBACK
    g0, g1, g2 = grad_S_V_times_sqrt_r(p[o + GRAD_V_P:o + GRAD_V_P + 6], s0, s1, s2, z0, z1, z2)
    u0, u1, u2 = unit3(g0, g1, g2, p[f], p[f + 1], p[f + 2])
    return L * u0, L * u1, L * u2


def xi_mixed(p, o, s0, s1, s2, z0, z1, z2):
    """L w/||w||, w = c_s S/||S|| + c_z Z/||Z|| + c_d d (d where w = 0)."""
    L = p[o + L_BOUND]
    cs, cz, cd, d = p[o + MIXED_CS], p[o + MIXED_CZ], p[o + MIXED_CD], o + MIXED_DIR
    a0, a1, a2 = unit3(s0, s1, s2, 0.0, 0.0, 0.0)
    b0, b1, b2 = unit3(z0, z1, z2, 0.0, 0.0, 0.0)
    u0, u1, u2 = unit3(cs * a0 + cz * b0 + cd * p[d], cs * a1 + cz * b1 + cd * p[d + 1],
                       cs * a2 + cz * b2 + cd * p[d + 2], p[d], p[d + 1], p[d + 2])
    return L * u0, L * u1, L * u2


def xi_of_kind(kind, p, o, t, s0, s1, s2, z0, z1, z2):
    """xi of one (non rate-limited) ``kind`` with parameters ``p[o:]`` at (t, S, Z).

    Parameters
    ----------
    kind : int
        One of the kind constants; ``ZERO`` and unknown kinds give 0 (callers validate).
    p : ndarray, shape (NPARAM,) or (NPARAM, ...)
    o : int
        0, or :data:`INNER` for the inner law of a rate-limited disturbance.
    t : float or ndarray
    s0, s1, s2, z0, z1, z2 : float or ndarray
        Components of S and Z.

    Returns
    -------
    tuple of 3 floats or ndarrays
    """
    if kind == SINE:
        return xi_sine(p, o, t)
    if kind == SQUARE:
        return xi_square(p, o, t)
    if kind == ROTATE:
        return xi_rotate(p, o, t)
    if kind == RANDOM:
        return xi_random(p, o, t)
    if kind == AGAINST_Z:
        return xi_against_Z(p, o, z0, z1, z2)
    if kind == ALONG_S:
        return xi_along_S(p, o, s0, s1, s2)
    if kind == GRAD_V:
        return xi_grad_V(p, o, s0, s1, s2, z0, z1, z2)
    if kind == MIXED:
        return xi_mixed(p, o, s0, s1, s2, z0, z1, z2)
    return 0.0, 0.0, 0.0


def rate_limited_step(x0, x1, x2, g0, g1, g2, limit):
    """x + clip(g - x, limit): move from x towards the target g by at most ``limit``."""
    d0, d1, d2 = g0 - x0, g1 - x1, g2 - x2
    nd = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    f = limit / np.maximum(nd, limit)   # limit/nd when over the limit, else exactly 1
    return x0 + d0 * f, x1 + d1 * f, x2 + d2 * f


#: Plain functions of this module that compiled kernels call.
KERNEL_FUNCTIONS = (unit3, splitmix64, random_sphere_point, random_unit_vector, xi_sine, xi_square, xi_rotate,
                    xi_random, xi_against_Z, xi_along_S, xi_grad_V, xi_mixed, xi_of_kind,
                    rate_limited_step)
