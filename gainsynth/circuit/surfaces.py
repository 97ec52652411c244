"""Sliding surfaces of the aerobatic circuit: equations (12), (16) and (29).

Every surface of the paper has the form

.. math::  \\mathbf S(\\mathbf e, t) = \\dot{\\mathbf e}_p + \\mathbf h(\\mathbf e_p, t),

where :math:`\\mathbf e_p = \\mathbf p - \\mathbf p_r` is the position error and
:math:`\\dot{\\mathbf e}_p` the velocity error (the reference is a fixed point, so
it is the vehicle velocity).  With the point-mass error dynamics (11),
:math:`\\ddot{\\mathbf e}_p = \\mathbf u + \\boldsymbol\\xi`, the time derivative is

.. math::  \\dot{\\mathbf S} = \\underbrace{\\frac{\\partial \\mathbf h}{\\partial \\mathbf e_p}
           \\dot{\\mathbf e}_p + \\frac{\\partial \\mathbf h}{\\partial t}}_{\\mathbf a(\\mathbf e, t)}
           + \\underbrace{I_3}_{\\mathbf b}(\\mathbf u + \\boldsymbol\\xi),

which is (40)-(41) of the paper with ``b = I`` (the term
:math:`\\mathbf S_f \\mathbf A \\mathbf x_r` of (40) vanishes because the reference
velocity in (9) is zero).  The controller (42) is then
``u = -a(e, t) + v`` with ``v`` the vector super-twisting term (43).

The element-wise helpers (:func:`log_term`, :func:`hopf_terms`, ...) use only
NumPy ufuncs, so the same source serves the vectorised surface objects below
and the compiled per-step kernel in :mod:`gainsynth.circuit._kernel`.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = [
    "AXIS_INDEX",
    "XZ_ROTATIONS",
    "PARAMETER_LENGTH",
    "SlidingSurface",
    "LogarithmicLineSurface",
    "HopfSurface",
    "VivianiSurface",
    "log_term",
    "log_term_slope",
    "hopf_terms",
    "hopf_jacobian",
    "viviani_terms",
    "viviani_y_time_derivative",
    "viviani_curve",
]

#: Index of each Cartesian axis name.
AXIS_INDEX = {"x": 0, "y": 1, "z": 2}

#: Length of the flat parameter vector handed to the compiled kernel.
PARAMETER_LENGTH = 9

#: Readings of the x-z coupling of (29) (see :class:`VivianiSurface`).
XZ_ROTATIONS = ("printed", "mirrored")

#: Integer codes of the surface kinds used by the compiled kernel.
LINE_CODE, HOPF_CODE, VIVIANI_CODE = 0, 1, 2


# --------------------------------------------------------------------------
# element-wise building blocks (NumPy arrays or scalars; numba-compilable)
# --------------------------------------------------------------------------
def log_term(e, c_prime, c, k_l):
    """Non-velocity part of one component of the logarithmic surface (12).

    Parameters
    ----------
    e : float or ndarray
        Position error component.
    c_prime, c, k_l : float or ndarray
        Positive design constants :math:`c'`, :math:`c`, :math:`k_l`.

    Returns
    -------
    float or ndarray
        :math:`c' e + c \\ln(k_l |e| + 1)\\,\\mathrm{sign}(e)`.
    """
    return c_prime * e + c * np.log(k_l * np.abs(e) + 1.0) * np.sign(e)


def log_term_slope(e, c_prime, c, k_l):
    """Derivative of :func:`log_term` with respect to ``e``.

    Returns
    -------
    float or ndarray
        :math:`c' + c k_l / (k_l |e| + 1)` (continuous at ``e = 0``).
    """
    return c_prime + c * k_l / (k_l * np.abs(e) + 1.0)


def hopf_terms(e_a, e_b, mu, gamma):
    """Non-velocity part of the two Hopf components of (16).

    Parameters
    ----------
    e_a, e_b : float or ndarray
        Errors along the first (``e_xp``) and second (``e_kp``) plane axis.
    mu, gamma : float
        Bifurcation parameter (limit-cycle radius ``sqrt(mu)``) and rotation
        parameter (angular rate ``-gamma``).

    Returns
    -------
    tuple
        ``(h_a, h_b)`` with
        :math:`h_a = -\\mu e_a - \\gamma e_b + e_a (e_a^2 + e_b^2)` and
        :math:`h_b = \\gamma e_a - \\mu e_b + e_b (e_a^2 + e_b^2)`.
    """
    r2 = e_a * e_a + e_b * e_b
    return (-mu * e_a - gamma * e_b + e_a * r2,
            gamma * e_a - mu * e_b + e_b * r2)


def hopf_jacobian(e_a, e_b, mu, gamma):
    """Jacobian of :func:`hopf_terms` with respect to ``(e_a, e_b)``.

    Returns
    -------
    tuple
        ``(dha_dea, dha_deb, dhb_dea, dhb_deb)``.
    """
    cross = 2.0 * e_a * e_b
    return (-mu + 3.0 * e_a * e_a + e_b * e_b,
            -gamma + cross,
            gamma + cross,
            -mu + e_a * e_a + 3.0 * e_b * e_b)


def viviani_terms(e_x, e_z, tau, alpha, r_v, xz_sign=1.0):
    """Non-velocity part of Viviani's-window surface (29).

    Parameters
    ----------
    e_x, e_z : float or ndarray
        Position errors along x and z.
    tau : float or ndarray
        Time argument of :math:`\\cos(\\alpha t)`.
    alpha, r_v : float
        Angular parameter and sphere radius of (32).
    xz_sign : float
        ``+1`` for (29) as printed; ``-1`` mirrors the x-z rotation (the sign of the
        coupling terms of the x and z rows), which reverses the sense in which the
        eight's x-z circle is flown (``docs/circuit.md``, circuit ``paper-table2``).

    Returns
    -------
    tuple
        ``(h_x, h_y, h_z) = (s (-alpha r_v + 2 alpha e_z), -alpha r_v cos(alpha tau),
        -2 s alpha e_x)`` with ``s = xz_sign``.
    """
    return (xz_sign * (-alpha * r_v + 2.0 * alpha * e_z),
            -alpha * r_v * np.cos(alpha * tau) + 0.0 * e_x,
            -2.0 * xz_sign * alpha * e_x)


def viviani_y_time_derivative(tau, alpha, r_v):
    """Partial time derivative of the y component of :func:`viviani_terms`.

    Returns
    -------
    float or ndarray
        :math:`\\alpha^2 r_v \\sin(\\alpha \\tau)`.
    """
    return alpha * alpha * r_v * np.sin(alpha * tau)


def viviani_curve(tau, alpha, r_v, xz_sign=1.0):
    """Viviani's window (33)-(36) translated so that it starts at the origin.

    Parameters
    ----------
    tau : ndarray
        Curve parameter (time).
    alpha, r_v : float
        Parameters of (32).
    xz_sign : float
        ``-1`` gives the mirror image ``x -> -x`` of the curve, the solution of the
        mirrored surface (see :func:`viviani_terms`).

    Returns
    -------
    tuple of ndarray
        ``(e_pos, e_vel)``, each of shape ``tau.shape + (3,)``: the error
        (34) and its time derivative (36).
    """
    tau = np.asarray(tau, dtype=float)
    s, c = np.sin(alpha * tau), np.cos(alpha * tau)
    e_pos = np.stack([xz_sign * r_v * c * s, r_v * s, r_v - r_v * c * c], axis=-1)
    e_vel = np.stack([xz_sign * alpha * r_v * (c * c - s * s), alpha * r_v * c,
                      2.0 * alpha * r_v * s * c], axis=-1)
    return e_pos, e_vel


# --------------------------------------------------------------------------
# surface objects
# --------------------------------------------------------------------------
def _split(e):
    e = np.asarray(e, dtype=float)
    if e.shape[-1] != 6:
        raise ValueError(f"error vector must have 6 entries (position, velocity), got shape {e.shape}")
    return e[..., :3], e[..., 3:]


class SlidingSurface(ABC):
    """Common interface of the sliding surfaces ``S = de/dt + h(e, t)``.

    ``e`` is the error vector (10) ``[e_x, e_y, e_z, de_x, de_y, de_z]`` with
    shape ``(6,)`` or ``(..., 6)``; ``t`` is the surface's own time argument (a
    scalar or an array broadcastable to ``e.shape[:-1]``).  Only
    :class:`VivianiSurface` depends on ``t``.
    """

    #: Name used in circuit TOML files.
    kind: ClassVar[str]
    #: Integer code for the compiled kernel.
    code: ClassVar[int]
    #: Equation number in the paper.
    equation: ClassVar[str]

    @abstractmethod
    def h(self, e_pos, t=0.0):
        """Non-velocity part ``h(e_p, t)`` of the surface, shape ``(..., 3)``."""

    @abstractmethod
    def h_jacobian(self, e_pos, t=0.0):
        """Jacobian ``dh/de_p``, shape ``(..., 3, 3)``."""

    @abstractmethod
    def h_time_derivative(self, e_pos, t=0.0):
        """Explicit time derivative ``dh/dt`` at fixed ``e_p``, shape ``(..., 3)``."""

    @abstractmethod
    def kernel_parameters(self):
        """Flat float vector of length :data:`PARAMETER_LENGTH` for the kernel."""

    @abstractmethod
    def describe(self):
        """JSON-serialisable description (kind and parameters)."""

    def S(self, e, t=0.0):
        """Sliding variable ``S(e, t)``.

        Parameters
        ----------
        e : array_like, shape (..., 6)
            Error vector (10).
        t : float or array_like
            Surface time.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        e_pos, e_vel = _split(e)
        return e_vel + self.h(e_pos, t)

    def a(self, e, t=0.0):
        """Drift term ``a(e, t)`` of (40)-(41), so that ``dS/dt = a + (u + xi)``.

        Parameters
        ----------
        e : array_like, shape (..., 6)
            Error vector (10).
        t : float or array_like
            Surface time.

        Returns
        -------
        ndarray, shape (..., 3)
            ``(dh/de_p) de_p/dt + dh/dt``.
        """
        e_pos, e_vel = _split(e)
        jac = self.h_jacobian(e_pos, t)
        return np.einsum("...ij,...j->...i", jac, e_vel) + self.h_time_derivative(e_pos, t)

    def b(self):
        """Input matrix ``b = S_f B`` of (41); the identity for every surface."""
        return np.eye(3)

    def sliding_velocity(self, e_pos, t=0.0):
        """Velocity field on the surface ``S = 0``: ``de_p/dt = -h(e_p, t)``."""
        return -self.h(e_pos, t)


def _vec3(value, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class LogarithmicLineSurface(SlidingSurface):
    """Straight-line surface (12): ``S_i = de_i + c'_i e_i + c_i ln(k_i|e_i|+1) sign(e_i)``.

    Parameters
    ----------
    c_prime, c, k_l : array_like of 3 floats (or a scalar for all axes)
        Positive design constants :math:`c'_j`, :math:`c_j`, :math:`k_l` of (12), (76).
    """

    c_prime: tuple = (2.0, 2.0, 2.0)
    c: tuple = (2.0, 2.0, 2.0)
    k_l: tuple = (1.0, 1.0, 1.0)

    kind: ClassVar[str] = "line"
    code: ClassVar[int] = LINE_CODE
    equation: ClassVar[str] = "(12)"

    def __post_init__(self):
        for name in ("c_prime", "c", "k_l"):
            object.__setattr__(self, name, tuple(float(x) for x in _vec3(getattr(self, name), name)))

    def h(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        return log_term(e_pos, np.array(self.c_prime), np.array(self.c), np.array(self.k_l))

    def h_jacobian(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        slope = log_term_slope(e_pos, np.array(self.c_prime), np.array(self.c), np.array(self.k_l))
        return slope[..., :, None] * np.eye(3)

    def h_time_derivative(self, e_pos, t=0.0):
        return np.zeros(np.shape(e_pos), dtype=float)

    def kernel_parameters(self):
        out = np.zeros(PARAMETER_LENGTH)
        out[0:3], out[3:6], out[6:9] = self.c_prime, self.c, self.k_l
        return out

    def describe(self):
        return {"kind": self.kind, "equation": self.equation, "c_prime": list(self.c_prime),
                "c": list(self.c), "k_l": list(self.k_l)}


@dataclass(frozen=True)
class HopfSurface(SlidingSurface):
    """Hopf-bifurcation surface (16) for the looping and the spiral.

    On ``S = 0`` the plane errors obey (17)-(18): a stable limit cycle of
    radius ``sqrt(mu)`` (for ``mu > 0``) traversed at angular rate
    ``d(theta)/dt = -gamma`` with ``theta = atan2(e_b, e_a)``; the normal error
    obeys the logarithmic law (19).

    Parameters
    ----------
    mu, gamma : float
        :math:`\\mu_p`, :math:`\\gamma_p` of (16).
    plane : tuple of two axis names
        ``(first, second)`` plane axes, i.e. ``(x, k)`` of (16): ``("x", "z")``
        for the looping (``k = z, q = y``), ``("x", "y")`` for the spiral.
    c_prime_q, c_q, k_lq : float
        Constants of the logarithmic normal component (third row of (16)).
    """

    mu: float = 1.0
    gamma: float = -3.0
    plane: tuple = ("x", "z")
    c_prime_q: float = 2.0
    c_q: float = 2.0
    k_lq: float = 1.0

    kind: ClassVar[str] = "hopf"
    code: ClassVar[int] = HOPF_CODE
    equation: ClassVar[str] = "(16)"

    def __post_init__(self):
        plane = tuple(self.plane)
        if len(plane) != 2 or any(a not in AXIS_INDEX for a in plane) or plane[0] == plane[1]:
            raise ValueError(f"plane must be two distinct axes among x, y, z, got {self.plane!r}")
        object.__setattr__(self, "plane", plane)
        for name in ("mu", "gamma", "c_prime_q", "c_q", "k_lq"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def axes(self):
        """Indices ``(a, b, q)`` of the two plane axes and the normal axis."""
        ia, ib = AXIS_INDEX[self.plane[0]], AXIS_INDEX[self.plane[1]]
        return ia, ib, 3 - ia - ib

    @property
    def radius(self):
        """Limit-cycle radius ``sqrt(mu)`` (0 for ``mu <= 0``)."""
        return float(np.sqrt(max(self.mu, 0.0)))

    def h(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        ia, ib, iq = self.axes
        out = np.empty_like(e_pos)
        out[..., ia], out[..., ib] = hopf_terms(e_pos[..., ia], e_pos[..., ib], self.mu, self.gamma)
        out[..., iq] = log_term(e_pos[..., iq], self.c_prime_q, self.c_q, self.k_lq)
        return out

    def h_jacobian(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        ia, ib, iq = self.axes
        jac = np.zeros(e_pos.shape + (3,))
        (jac[..., ia, ia], jac[..., ia, ib],
         jac[..., ib, ia], jac[..., ib, ib]) = hopf_jacobian(e_pos[..., ia], e_pos[..., ib],
                                                             self.mu, self.gamma)
        jac[..., iq, iq] = log_term_slope(e_pos[..., iq], self.c_prime_q, self.c_q, self.k_lq)
        return jac

    def h_time_derivative(self, e_pos, t=0.0):
        return np.zeros(np.shape(e_pos), dtype=float)

    def kernel_parameters(self):
        ia, ib, iq = self.axes
        out = np.zeros(PARAMETER_LENGTH)
        out[:8] = [self.mu, self.gamma, self.c_prime_q, self.c_q, self.k_lq, ia, ib, iq]
        return out

    def describe(self):
        return {"kind": self.kind, "equation": self.equation, "mu": self.mu, "gamma": self.gamma,
                "plane": list(self.plane), "c_prime_q": self.c_prime_q, "c_q": self.c_q,
                "k_lq": self.k_lq}


@dataclass(frozen=True)
class VivianiSurface(SlidingSurface):
    """Viviani's-window surface (29) for the eight on a sphere.

    On ``S = 0`` the error follows (37); started at ``e = 0`` with surface time
    ``t = 0`` it traces the curve (34) (see :func:`viviani_curve`).

    Parameters
    ----------
    alpha : float
        Angular parameter :math:`\\alpha` (period ``2 pi / |alpha|``).
    r_v : float
        Sphere radius :math:`r_v`.
    xz_rotation : {"printed", "mirrored"}
        ``"printed"``: (29) as printed.  ``"mirrored"``: the signs of the x-z
        coupling (the x and z rows' non-velocity terms) are flipped, so the x-z
        circle is flown the other way round (the reading that reproduces Table 2,
        ``docs/circuit.md``).
    """

    alpha: float = -3.0
    r_v: float = 1.0
    xz_rotation: str = "printed"

    kind: ClassVar[str] = "viviani"
    code: ClassVar[int] = VIVIANI_CODE
    equation: ClassVar[str] = "(29)"

    def __post_init__(self):
        object.__setattr__(self, "alpha", float(self.alpha))
        object.__setattr__(self, "r_v", float(self.r_v))
        if self.xz_rotation not in XZ_ROTATIONS:
            raise ValueError(f"xz_rotation must be one of {', '.join(XZ_ROTATIONS)}, got {self.xz_rotation!r}")

    @property
    def xz_sign(self):
        """``+1`` for the printed x-z rotation, ``-1`` for the mirrored one."""
        return 1.0 if self.xz_rotation == "printed" else -1.0

    def h(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        t = np.broadcast_to(np.asarray(t, dtype=float), e_pos.shape[:-1])
        hx, hy, hz = viviani_terms(e_pos[..., 0], e_pos[..., 2], t, self.alpha, self.r_v, self.xz_sign)
        return np.stack([hx, hy, hz], axis=-1)

    def h_jacobian(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        jac = np.zeros(e_pos.shape + (3,))
        jac[..., 0, 2] = 2.0 * self.xz_sign * self.alpha
        jac[..., 2, 0] = -2.0 * self.xz_sign * self.alpha
        return jac

    def h_time_derivative(self, e_pos, t=0.0):
        e_pos = np.asarray(e_pos, dtype=float)
        t = np.broadcast_to(np.asarray(t, dtype=float), e_pos.shape[:-1])
        out = np.zeros(e_pos.shape)
        out[..., 1] = viviani_y_time_derivative(t, self.alpha, self.r_v)
        return out

    def kernel_parameters(self):
        out = np.zeros(PARAMETER_LENGTH)
        out[:3] = [self.alpha, self.r_v, self.xz_sign]
        return out

    def describe(self):
        return {"kind": self.kind, "equation": self.equation, "alpha": self.alpha, "r_v": self.r_v,
                "xz_rotation": self.xz_rotation}

