"""DisturbanceBound library for the closed loop (44): xi(t, S, Z) with ||xi|| <= L.

Every disturbance is a :class:`DisturbanceSpec`: an integer *kind* plus a fixed-length
parameter vector.  Each kind's formula is written once, in :mod:`gainsynth.simulation.kinds`
(with the named offsets of the parameter layout); this module evaluates it with NumPy
(:meth:`DisturbanceSpec.__call__`, :func:`evaluate`) and the compiled integrator of
:mod:`gainsynth.simulation.sliding` compiles the same functions, without any Python call-back.

Kinds (parameter layout in brackets, ``p[0]`` is always the norm bound ``L``):

``ZERO``
    xi = 0.
``SINE`` [A(3), omega(3), phase(3)]
    xi_i = A_i sin(omega_i t + phase_i); ||xi|| <= ||A||, ||xi_dot|| <= ||A * omega||.
    The paper's disturbance is A_i = L/sqrt(3), omega_i = 3.5, phase_i = 0.
``SQUARE`` [period, phase, d1(3), d2(3), duty]
    xi = L d1 during the first ``duty`` fraction of each period, L d2 otherwise (unit d1, d2).
    d2 = -d1 is the classical square wave, ``duty = 1`` a constant.
``ROTATE`` [omega, phase, e1(3), e2(3)]
    xi = L (cos(omega t + phase) e1 + sin(omega t + phase) e2), e1 ⟂ e2 unit:
    ||xi|| = L and ||xi_dot|| = L |omega|.
``RANDOM`` [dwell, seed]
    Piecewise constant, norm L, a new pseudo-random direction (uniform on the sphere, from a
    counter-based hash of (seed, segment index), so no table is stored) every ``dwell``.
``AGAINST_Z`` [fallback(3)]
    xi = -L Z/||Z|| (fallback direction at Z = 0): the disturbance the integral term must
    cancel, pushed away from it.
``ALONG_S`` [fallback(3)]
    xi = +L S/||S||: pushes the sliding variable outward.
``GRAD_V`` [p11, p12, p13, p22, p23, p33, fallback(3)]
    xi = L grad_S V/||grad_S V|| for V = zeta^T (P ⊗ I3) zeta, zeta = [S/||S||^(1/2); S; Z]:
    the pointwise maximiser of dV/dt over ||xi|| <= L (xi enters only the S equation), i.e.
    the disturbance that pushes hardest against the Lyapunov function.
``MIXED`` [c_s, c_z, c_d, d(3)]
    xi = L w/||w||, w = c_s S/||S|| + c_z Z/||Z|| + c_d d: a parametrised switching
    state-feedback law, tuned by :func:`gainsynth.simulation.adversary.search_adversary`.
``RATE_LIMITED`` [L_dot, inner kind, (inner parameters at p[12:24])]
    xi follows the *inner* disturbance's value with speed at most ``L_dot``
    (xi_{n+1} = xi_n + clip(target - xi_n, h L_dot)); the step stays inside the ball because
    the ball is convex.  This turns any adversary above (square waves, feedback laws) into
    one that respects ||xi_dot|| <= L_dot, which is what a certificate assuming a Lipschitz
    disturbance must be tested with.  Evaluated per integration step (zero-order hold within
    a step).

Every factory below returns a spec whose ``L`` (and ``L_dot`` when not ``None``) it respects
by construction; the tests check this numerically for every registered name.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from gainsynth.errors import BadInputError
from gainsynth.gains import positive
from gainsynth.simulation.kinds import (
    AGAINST_Z,
    ALONG_S,
    FALLBACK,
    FEEDBACK_KINDS,
    GRAD_V,
    GRAD_V_FALLBACK,
    GRAD_V_P,
    INNER,
    KIND_NAMES,
    L_BOUND,
    MIXED,
    MIXED_CD,
    MIXED_CS,
    MIXED_CZ,
    MIXED_DIR,
    NPARAM,
    RANDOM,
    RANDOM_DWELL,
    RANDOM_SEED,
    RATE_INNER_KIND,
    RATE_LIMIT,
    RATE_LIMITED,
    ROTATE,
    ROTATE_E1,
    ROTATE_E2,
    ROTATE_OMEGA,
    ROTATE_PHASE,
    SINE,
    SINE_AMPLITUDE,
    SINE_OMEGA,
    SINE_PHASE,
    SQUARE,
    SQUARE_DIR1,
    SQUARE_DIR2,
    SQUARE_DUTY,
    SQUARE_PERIOD,
    SQUARE_PHASE,
    ZERO,
    random_unit_vector,
    xi_of_kind,
)
from gainsynth.simulation.lyapunov import grad_S_V_times_sqrt_r, p_to_vec

_DIAG = np.ones(3) / math.sqrt(3.0)


@dataclass(frozen=True)
class DisturbanceSpec:
    """One disturbance xi(t, S, Z), evaluable in NumPy and in the compiled integrator.

    Parameters
    ----------
    name : str
        Short label used in reports and violation messages (includes the parameters).
    kind : int
        One of the module constants (``SINE``, ``SQUARE``, ...).
    params : numpy.ndarray
        Shape ``(NPARAM,)``; ``params[0]`` is the norm bound ``L``.
    L : float
        Bound ||xi(t)|| <= L that this disturbance respects by construction.
    L_dot : float or None
        Bound on ||d xi/dt|| if the disturbance is Lipschitz in time, else ``None``
        (discontinuous or state-feedback laws).
    """

    name: str
    kind: int
    params: np.ndarray = field(repr=False)
    L: float
    L_dot: float | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.params, dtype=float).reshape(-1)
        if p.shape != (NPARAM,):
            raise BadInputError(f"disturbance params must have length {NPARAM}, got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise BadInputError(f"disturbance {self.name!r} has non-finite parameters")
        object.__setattr__(self, "params", p)

    @property
    def feedback(self) -> bool:
        """True if xi depends on the state (S, Z)."""
        k = int(self.params[RATE_INNER_KIND]) if self.kind == RATE_LIMITED else self.kind
        return k in FEEDBACK_KINDS

    def __call__(self, t, S, Z) -> np.ndarray:
        """Evaluate xi at time(s) ``t`` and state(s) ``S``, ``Z`` (NumPy, batched).

        ``RATE_LIMITED`` needs a memory and is only meaningful inside a simulation; called
        here it returns the *target* of the inner law (still of norm <= L).
        """
        S = np.asarray(S, dtype=float)
        Z = np.asarray(Z, dtype=float)
        shape = np.broadcast_shapes(np.shape(t) + (3,), S.shape, Z.shape)
        t = np.broadcast_to(np.asarray(t, dtype=float)[..., None], shape)[..., 0]
        S = np.broadcast_to(S, shape)
        Z = np.broadcast_to(Z, shape)
        if self.kind == RATE_LIMITED:
            return evaluate(int(self.params[RATE_INNER_KIND]), self.params[INNER:], t, S, Z)
        return evaluate(self.kind, self.params, t, S, Z)

    def to_json(self) -> dict:
        return {"name": self.name, "kind": KIND_NAMES[self.kind], "L": self.L,
                "L_dot": self.L_dot}


# --------------------------------------------------------------------------------------
# NumPy evaluation of the shared formulas of gainsynth.simulation.kinds
# --------------------------------------------------------------------------------------
def _components(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return v[..., 0], v[..., 1], v[..., 2]


def random_direction(seed, segment) -> np.ndarray:
    """Pseudo-random unit vector for (seed, segment), identical in NumPy and compiled code.

    Parameters
    ----------
    seed, segment : array_like of integer values

    Returns
    -------
    ndarray, shape (..., 3)
    """
    with np.errstate(over="ignore"):
        return np.stack(np.broadcast_arrays(*random_unit_vector(np.asarray(seed, dtype=float),
                                                                np.asarray(segment, dtype=float))), axis=-1)


def grad_S_direction(P6: np.ndarray, S: np.ndarray, Z: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vector along grad_S V (V of the attractive ellipsoid), batched; ``fallback`` at S = 0.

    Parameters
    ----------
    P6 : array_like, shape (6,) or (..., 6)
        (p11, p12, p13, p22, p23, p33).
    S, Z : array_like, shape (..., 3)
    fallback : array_like, shape (3,) or (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)

    Notes
    -----
    Computed from :func:`gainsynth.simulation.lyapunov.grad_S_V_times_sqrt_r` (the r^(1/2)
    factor removes the singularity without changing the direction).
    """
    S = np.asarray(S, dtype=float)
    Z = np.asarray(Z, dtype=float)
    Pv = np.moveaxis(np.asarray(P6, dtype=float), -1, 0)
    g = np.stack(np.broadcast_arrays(*grad_S_V_times_sqrt_r(Pv, *_components(S), *_components(Z))), axis=-1)
    n = np.linalg.norm(g, axis=-1, keepdims=True)
    ok = n > 0
    return np.where(ok, g / np.where(ok, n, 1.0), fallback)


def evaluate(kind: int, params: np.ndarray, t: np.ndarray, S: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Evaluate one (non rate-limited) kind for a batch.

    Parameters
    ----------
    kind : int
    params : ndarray, shape (NPARAM,) or (..., NPARAM) broadcastable against ``t``
    t : ndarray, shape (...)
    S, Z : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    BadInputError
        Unknown (or rate-limited) kind.
    """
    if kind not in KIND_NAMES or kind == RATE_LIMITED:
        raise BadInputError(f"unknown disturbance kind {kind!r}")
    p = np.asarray(params, dtype=float)
    t = np.asarray(t, dtype=float)
    S = np.asarray(S, dtype=float)
    Z = np.asarray(Z, dtype=float)
    shape = np.broadcast_shapes(t.shape, p.shape[:-1], S.shape[:-1], Z.shape[:-1])
    with np.errstate(over="ignore"):
        x = xi_of_kind(kind, np.moveaxis(p, -1, 0), 0, t, *_components(S), *_components(Z))
    return np.stack([np.broadcast_to(c, shape) for c in x], axis=-1)


# --------------------------------------------------------------------------------------
# factories
# --------------------------------------------------------------------------------------
def _params(L: float, values: dict[int, ArrayLike]) -> np.ndarray:
    """Parameter vector with ``p[L_BOUND] = L`` and each value (scalar or vector) at its offset."""
    p = np.zeros(NPARAM)
    p[L_BOUND] = L
    for i, v in values.items():
        arr = np.atleast_1d(np.asarray(v, dtype=float))
        p[i:i + arr.size] = arr
    return p


def _direction(d, name: str = "direction") -> np.ndarray:
    d = np.asarray(d, dtype=float).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise BadInputError(f"{name} must be a finite 3-vector, got {d!r}")
    n = np.linalg.norm(d)
    if n == 0:
        raise BadInputError(f"{name} must be non-zero")
    return d / n


def _fmt(d: np.ndarray) -> str:
    return "(" + ",".join(f"{x:.2g}" for x in d) + ")"


def zero(L: float = 1.0) -> DisturbanceSpec:
    """xi = 0.

    Parameters
    ----------
    L : float
        Nominal norm bound (kept for reports).

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    return DisturbanceSpec("zero", ZERO, _params(L, {}), L, 0.0)


def paper_sinusoid(L: float, omega: float = 3.5, phases: Sequence[float] = (0.0, 0.0, 0.0)) -> DisturbanceSpec:
    """The paper's xi_i = A sin(omega t) on each axis, scaled so that ||xi|| <= L (A = L/sqrt 3).

    With the paper's L = 0.35 sqrt(3) this is exactly 0.35 sin(3.5 t) per axis.

    Parameters
    ----------
    L : float
        Norm bound.
    omega : float
        Angular frequency (rad/s); ``L_dot = L omega``.
    phases : sequence of 3 floats

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    omega = positive("omega", omega)
    A = np.full(3, L / math.sqrt(3.0))
    ph = np.asarray(phases, dtype=float)
    return DisturbanceSpec(f"sine(w={omega:.3g})", SINE, _params(L, {SINE_AMPLITUDE: A, SINE_OMEGA: np.full(3, omega),
                                                                        SINE_PHASE: ph}),
                           L, L * omega)


def sine(L: float, amplitudes: Sequence[float], omegas: Sequence[float],
         phases: Sequence[float] = (0.0, 0.0, 0.0)) -> DisturbanceSpec:
    """General per-axis sinusoid; ``amplitudes`` are rescaled if their norm exceeds L.

    Parameters
    ----------
    L : float
    amplitudes, omegas, phases : sequence of 3 floats

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    A = np.asarray(amplitudes, dtype=float)
    if np.linalg.norm(A) > L:
        A = A * (L / np.linalg.norm(A))
    w = np.asarray(omegas, dtype=float)
    return DisturbanceSpec(f"sine(A={_fmt(A)},w={_fmt(w)})", SINE,
                           _params(L, {SINE_AMPLITUDE: A, SINE_OMEGA: w, SINE_PHASE: np.asarray(phases, float)}), L,
                           float(np.linalg.norm(A * w)))


def square_wave(L: float, period: float, direction=_DIAG, *, phase: float = 0.0,
                direction2=None, duty: float = 0.5) -> DisturbanceSpec:
    """Square wave of norm L: L d1 for a ``duty`` fraction of each period, then L d2 (default -d1).

    Parameters
    ----------
    L, period : float
    direction : array_like, shape (3,)
        d1 (normalised).
    phase : float
        In periods.
    direction2 : array_like, shape (3,), optional
        d2 (default -d1).
    duty : float
        In [0, 1].

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    period = positive("period", period)
    d1 = _direction(direction)
    d2 = -d1 if direction2 is None else _direction(direction2, "direction2")
    if not 0.0 <= duty <= 1.0:
        raise BadInputError(f"duty must be in [0, 1], got {duty!r}")
    tag = "" if direction2 is None else f",d2={_fmt(d2)}"
    return DisturbanceSpec(f"square(T={period:.3g},d={_fmt(d1)}{tag},ph={phase:.2g},duty={duty:.2g})",
                           SQUARE, _params(L, {SQUARE_PERIOD: period, SQUARE_PHASE: phase, SQUARE_DIR1: d1,
                                              SQUARE_DIR2: d2, SQUARE_DUTY: duty}), L, None)


def constant(L: float, direction=_DIAG) -> DisturbanceSpec:
    """Constant xi = L d (sliding is possible: Z must converge to -xi, so ||Z|| -> L).

    Parameters
    ----------
    L : float
    direction : array_like, shape (3,)

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    d = _direction(direction)
    return DisturbanceSpec(f"constant(d={_fmt(d)})", SQUARE,
                           _params(L, {SQUARE_PERIOD: 1.0, SQUARE_PHASE: 0.0, SQUARE_DIR1: d,
                                       SQUARE_DIR2: d, SQUARE_DUTY: 1.0}), L, 0.0)


def rotating(L: float, omega: float, e1=(1.0, 0.0, 0.0), e2=(0.0, 1.0, 0.0), phase: float = 0.0) -> DisturbanceSpec:
    """Direction rotating at ``omega`` in the plane (e1, e2) with constant norm L.

    Parameters
    ----------
    L, omega : float
    e1, e2 : array_like, shape (3,)
        The plane (e2 is orthogonalised against e1).
    phase : float

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    omega = positive("omega", omega)
    a = _direction(e1, "e1")
    b = np.asarray(e2, dtype=float) - a * np.dot(a, e2)
    b = _direction(b, "e2 (orthogonalised)")
    return DisturbanceSpec(f"rotate(w={omega:.3g},e1={_fmt(a)},e2={_fmt(b)})", ROTATE,
                           _params(L, {ROTATE_OMEGA: omega, ROTATE_PHASE: phase, ROTATE_E1: a, ROTATE_E2: b}),
                           L, L * omega)


def random_switching(L: float, dwell: float, seed: int = 0) -> DisturbanceSpec:
    """Norm-L piecewise-constant disturbance, new random direction every ``dwell``.

    Parameters
    ----------
    L, dwell : float
    seed : int

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    dwell = positive("dwell", dwell)
    return DisturbanceSpec(f"random(dwell={dwell:.3g},seed={int(seed)})", RANDOM,
                           _params(L, {RANDOM_DWELL: dwell, RANDOM_SEED: float(int(seed))}), L, None)


def against_Z(L: float, fallback=_DIAG) -> DisturbanceSpec:
    """State feedback xi = -L Z/||Z||.

    Parameters
    ----------
    L : float
    fallback : array_like, shape (3,)
        Direction of -xi at Z = 0.

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    return DisturbanceSpec("against-Z", AGAINST_Z, _params(L, {FALLBACK: _direction(fallback)}), L, None)


def along_S(L: float, fallback=_DIAG) -> DisturbanceSpec:
    """State feedback xi = +L S/||S||.

    Parameters
    ----------
    L : float
    fallback : array_like, shape (3,)
        Direction at S = 0.

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    return DisturbanceSpec("along-S", ALONG_S, _params(L, {FALLBACK: _direction(fallback)}), L, None)


def against_lyapunov(L: float, P, fallback=_DIAG) -> DisturbanceSpec:
    """xi = L grad_S V/||grad_S V||: maximises dV/dt pointwise (V of the ellipsoid ``P``).

    Parameters
    ----------
    L : float
    P : array_like, shape (3, 3)
    fallback : array_like, shape (3,)
        Direction at S = 0.

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    return DisturbanceSpec("grad-V", GRAD_V, _params(L, {GRAD_V_P: p_to_vec(P),
                                                                   GRAD_V_FALLBACK: _direction(fallback)}), L, None)


def mixed_feedback(L: float, c_s: float, c_z: float, c_d: float = 0.0, direction=_DIAG) -> DisturbanceSpec:
    """xi = L w/||w||, w = c_s S/||S|| + c_z Z/||Z|| + c_d d.

    Parameters
    ----------
    L : float
    c_s, c_z, c_d : float
        Weights.
    direction : array_like, shape (3,)
        d (also the fallback where w = 0).

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L = positive("L", L)
    d = _direction(direction)
    return DisturbanceSpec(f"mixed(cs={c_s:.2g},cz={c_z:.2g},cd={c_d:.2g},d={_fmt(d)})", MIXED,
                           _params(L, {MIXED_CS: c_s, MIXED_CZ: c_z, MIXED_CD: c_d, MIXED_DIR: d}), L, None)


def rate_limited(inner: DisturbanceSpec, L_dot: float) -> DisturbanceSpec:
    """Follow ``inner`` with ||xi_dot|| <= L_dot (see module docstring).

    Parameters
    ----------
    inner : DisturbanceSpec
        Followed law (a rate-limited one is unwrapped, its rate kept if smaller).
    L_dot : float

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Non-positive bounds or rates, zero or non-finite directions.
    """
    L_dot = positive("L_dot", L_dot)
    if inner.kind == RATE_LIMITED:
        inner_kind, inner_p = int(inner.params[RATE_INNER_KIND]), inner.params[INNER:]
        L_dot = min(L_dot, float(inner.params[RATE_LIMIT]))
    else:
        inner_kind, inner_p = inner.kind, inner.params
    if np.any(inner_p[NPARAM - INNER:] != 0):
        raise BadInputError(f"disturbance {inner.name!r} has too many parameters to be rate-limited")
    p = np.zeros(NPARAM)
    p[L_BOUND], p[RATE_LIMIT], p[RATE_INNER_KIND] = inner.L, L_dot, inner_kind
    p[INNER:] = inner_p[:NPARAM - INNER]
    ld = L_dot if inner.L_dot is None else min(L_dot, inner.L_dot)
    return DisturbanceSpec(f"ratelim({L_dot:.3g},{inner.name})", RATE_LIMITED, p, inner.L, ld)


# --------------------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------------------
#: name -> factory(L, **options).  Factories needing more than L take keyword options.
REGISTRY: dict[str, Callable[..., DisturbanceSpec]] = {
    "zero": lambda L, **kw: zero(L),
    "paper": lambda L, **kw: paper_sinusoid(L, **kw),
    "sine": sine,
    "square": lambda L, period=2.0, **kw: square_wave(L, period, **kw),
    "constant": constant,
    "rotating": lambda L, omega=3.5, **kw: rotating(L, omega, **kw),
    "random": lambda L, dwell=0.5, **kw: random_switching(L, dwell, **kw),
    "against-Z": against_Z,
    "along-S": along_S,
    "grad-V": against_lyapunov,
    "mixed": lambda L, c_s=1.0, c_z=-1.0, **kw: mixed_feedback(L, c_s, c_z, **kw),
}


def available() -> list[str]:
    """Registered disturbance names."""
    return sorted(REGISTRY)


def make(name: str, L: float, **options) -> DisturbanceSpec:
    """Build a registered disturbance by name.

    Parameters
    ----------
    name : str
        A key of :data:`REGISTRY`.
    L : float
        Norm bound.
    **options
        The factory's keyword options.

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    BadInputError
        Unknown name (the message lists the known ones) or bad options.
    """
    try:
        factory = REGISTRY[name]
    except (KeyError, TypeError):
        raise BadInputError(f"unknown disturbance {name!r}; known: {', '.join(available())}") from None
    try:
        return factory(L, **options)
    except TypeError as exc:
        raise BadInputError(f"bad options for disturbance {name!r}: {exc}") from None


# --------------------------------------------------------------------------------------
# standard batches
# --------------------------------------------------------------------------------------
def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)


def library(L: float, *, L_dot: float | None = None, P=None, quick: bool = True,
            seed: int = 0) -> list[DisturbanceSpec]:
    """The adversarial batch used by :func:`gainsynth.simulation.crosscheck.cross_check`.

    Parameters
    ----------
    L : float
        Norm bound every member respects.
    L_dot : float, optional
        If given, the certificate assumes ||xi_dot|| <= L_dot: smooth members use the
        largest admissible frequency and every discontinuous / feedback member is wrapped
        by :func:`rate_limited`, so that *all* members respect both bounds.
    P : array_like, optional
        3x3 ellipsoid matrix; adds the grad-V adversary.
    quick : bool
        Small batch (about a dozen members) or a thorough one (about a hundred).
    seed : int
        Seed of the random members.
    """
    L = positive("L", L)
    rng = np.random.default_rng(seed)
    omega_max = None if L_dot is None else positive("L_dot", L_dot) / L
    out: list[DisturbanceSpec] = []
    # smooth members
    w_paper = 3.5 if omega_max is None else min(3.5, omega_max)
    out.append(paper_sinusoid(L, w_paper))
    if omega_max is not None and omega_max > w_paper:
        out.append(paper_sinusoid(L, omega_max))
    rot_w = [omega_max if omega_max is not None else 3.5]
    if not quick:
        base = omega_max if omega_max is not None else 3.5
        rot_w = sorted(set([base, base / 4, base / 16] + ([] if omega_max is not None else [14.0, 50.0])))
    for w in rot_w:
        out.append(rotating(L, w))
    out.append(constant(L, _DIAG))
    # discontinuous members
    rough: list[DisturbanceSpec] = []
    if quick:
        periods, dirs = [0.3, 2.0, 10.0], [_DIAG]
    else:
        periods = list(np.geomspace(0.02, 40.0, 14))
        dirs = list(_fibonacci_sphere(4))
    for T in periods:
        for d in dirs:
            rough.append(square_wave(L, T, d))
    if not quick:
        for T in (0.5, 3.0, 12.0):
            for duty in (0.2, 0.8):
                rough.append(square_wave(L, T, _DIAG, duty=duty, direction2=(1.0, 0.0, 0.0)))
        for dwell in (0.05, 0.3, 2.0):
            for s in range(3):
                rough.append(random_switching(L, dwell, seed=seed * 1000 + s))
        for _ in range(6):
            c = rng.normal(size=3)
            rough.append(mixed_feedback(L, c[0], c[1], c[2], rng.normal(size=3)))
        rough.append(constant(L, (1.0, 0.0, 0.0)))
    else:
        rough.append(random_switching(L, 0.5, seed=seed))
    rough += [against_Z(L), along_S(L), mixed_feedback(L, 1.0, -1.0)]
    if P is not None:
        rough.append(against_lyapunov(L, P))
    if L_dot is not None:
        rough = [rate_limited(d, L_dot) for d in rough]
    out += rough
    return out


def check_bounds(spec: DisturbanceSpec, t: np.ndarray, S: np.ndarray, Z: np.ndarray,
                 rtol: float = 1e-12) -> float:
    """Largest ||xi||/L - 1 over the given samples (<= rtol means the bound holds).

    Parameters
    ----------
    spec : DisturbanceSpec
    t : ndarray, shape (n,)
    S, Z : ndarray, shape (n, 3)
    rtol : float
        Unused (the caller compares the result with its tolerance).

    Returns
    -------
    float
    """
    xi = spec(t, S, Z)
    return float(np.max(np.linalg.norm(xi, axis=-1)) / spec.L - 1.0)


__all__ = [
    "DisturbanceSpec", "NPARAM", "KIND_NAMES", "REGISTRY", "available", "make", "library",
    "zero", "paper_sinusoid", "sine", "square_wave", "constant", "rotating", "random_switching",
    "against_Z", "along_S", "against_lyapunov", "mixed_feedback", "rate_limited", "evaluate",
    "p_to_vec", "grad_S_direction", "random_direction", "check_bounds", "FEEDBACK_KINDS",
    "ZERO", "SINE", "SQUARE", "ROTATE", "RANDOM", "AGAINST_Z", "ALONG_S", "GRAD_V", "MIXED",
    "RATE_LIMITED", "INNER",
]
