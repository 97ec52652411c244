"""Disturbance library for the closed loop (44): xi(t, S, Z) with ||xi|| <= L.

Every disturbance is a :class:`DisturbanceSpec`: an integer *kind* plus a fixed-length
parameter vector, so that the same object is evaluated by the NumPy reference
implementation (:meth:`DisturbanceSpec.__call__`, :func:`evaluate`) and, without any
Python call-back, inside the compiled batch integrator of :mod:`gainsynth.simulation.sliding`.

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
    state-feedback law, tuned by :func:`search_adversary`.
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
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.gains import positive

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
        k = int(self.params[2]) if self.kind == RATE_LIMITED else self.kind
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
            return evaluate(int(self.params[2]), self.params[INNER:], t, S, Z)
        return evaluate(self.kind, self.params, t, S, Z)

    def to_json(self) -> dict:
        return {"name": self.name, "kind": KIND_NAMES[self.kind], "L": self.L,
                "L_dot": self.L_dot}


# --------------------------------------------------------------------------------------
# NumPy reference evaluation (the compiled twin lives in sliding.py)
# --------------------------------------------------------------------------------------
def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > 0
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """Counter-based hash (SplitMix64 finaliser) on uint64 arrays (wrap-around intended)."""
    with np.errstate(over="ignore"):
        x = (x + np.uint64(0x9E3779B97F4A7C15)).astype(np.uint64)
        x = ((x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)).astype(np.uint64)
        x = ((x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)).astype(np.uint64)
        return x ^ (x >> np.uint64(31))


def random_direction(seed, segment) -> np.ndarray:
    """Pseudo-random unit vector for (seed, segment), identical in NumPy and compiled code."""
    seed = np.asarray(seed).astype(np.int64).astype(np.uint64)
    seg = np.asarray(segment).astype(np.int64).astype(np.uint64)
    with np.errstate(over="ignore"):
        key = (seed * np.uint64(0x100000001B3) + seg).astype(np.uint64)
    h1 = _splitmix64(key)
    h2 = _splitmix64(h1)
    u1 = (h1 >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    u2 = (h2 >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    z = 2.0 * u1 - 1.0
    rho = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * u2
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)


def grad_S_direction(P6: np.ndarray, S: np.ndarray, Z: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vector along grad_S V (V of the attractive ellipsoid), batched; ``fallback`` at S = 0.

    With r = ||S||, u = S/r, a = u·Z::

        r^(1/2) grad_S V = (p11 r^(1/2) + 3 p12 r + 2 p22 r^(3/2) - p13 a) u + 2 (p13 + p23 r^(1/2)) Z

    (the r^(1/2) factor removes the singularity without changing the direction).
    """
    p11, p12, p13, p22, p23, _ = (P6[..., i:i + 1] for i in range(6))
    r = np.linalg.norm(S, axis=-1, keepdims=True)
    ok = r > 0
    u = np.where(ok, S / np.where(ok, r, 1.0), 0.0)
    q = np.sqrt(r)
    a = np.sum(u * Z, axis=-1, keepdims=True)
    g = (p11 * q + 3 * p12 * r + 2 * p22 * r * q - p13 * a) * u + 2 * (p13 + p23 * q) * Z
    g = np.where(ok, g, 0.0)
    return _unit(g, fallback)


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
    """
    p = np.asarray(params, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    L = p[..., 0:1]
    if kind == ZERO:
        return np.zeros(np.broadcast_shapes(t.shape[:-1] + (3,), S.shape))
    if kind == SINE:
        return p[..., 1:4] * np.sin(p[..., 4:7] * t + p[..., 7:10])
    if kind == SQUARE:
        period, phase, d1, d2, duty = p[..., 1:2], p[..., 2:3], p[..., 3:6], p[..., 6:9], p[..., 9:10]
        frac = np.mod(t / period + phase, 1.0)
        return L * np.where(frac < duty, d1, d2)
    if kind == ROTATE:
        th = p[..., 1:2] * t + p[..., 2:3]
        return L * (np.cos(th) * p[..., 3:6] + np.sin(th) * p[..., 6:9])
    if kind == RANDOM:
        seg = np.floor(t[..., 0] / p[..., 1])
        return L * random_direction(p[..., 2], seg)
    if kind == AGAINST_Z:
        return -L * _unit(Z, -p[..., 1:4])
    if kind == ALONG_S:
        return L * _unit(S, p[..., 1:4])
    if kind == GRAD_V:
        return L * grad_S_direction(p[..., 1:7], S, Z, p[..., 7:10])
    if kind == MIXED:
        w = (p[..., 1:2] * _unit(S, np.zeros(3)) + p[..., 2:3] * _unit(Z, np.zeros(3))
             + p[..., 3:4] * p[..., 4:7])
        return L * _unit(w, p[..., 4:7])
    raise BadInputError(f"unknown disturbance kind {kind!r}")


# --------------------------------------------------------------------------------------
# factories
# --------------------------------------------------------------------------------------
def _params(L: float, values: dict[int, Sequence[float] | float]) -> np.ndarray:
    p = np.zeros(NPARAM)
    p[0] = L
    for i, v in values.items():
        v = np.atleast_1d(np.asarray(v, dtype=float))
        p[i:i + v.size] = v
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
    """xi = 0."""
    L = positive("L", L)
    return DisturbanceSpec("zero", ZERO, _params(L, {}), L, 0.0)


def paper_sinusoid(L: float, omega: float = 3.5, phases: Sequence[float] = (0.0, 0.0, 0.0)) -> DisturbanceSpec:
    """The paper's xi_i = A sin(omega t) on each axis, scaled so that ||xi|| <= L (A = L/sqrt 3).

    With the paper's L = 0.35 sqrt(3) this is exactly 0.35 sin(3.5 t) per axis.
    """
    L = positive("L", L)
    omega = positive("omega", omega)
    A = np.full(3, L / math.sqrt(3.0))
    ph = np.asarray(phases, dtype=float)
    return DisturbanceSpec(f"sine(w={omega:.3g})", SINE, _params(L, {1: A, 4: np.full(3, omega), 7: ph}),
                           L, L * omega)


def sine(L: float, amplitudes: Sequence[float], omegas: Sequence[float],
         phases: Sequence[float] = (0.0, 0.0, 0.0)) -> DisturbanceSpec:
    """General per-axis sinusoid; ``amplitudes`` are rescaled if their norm exceeds L."""
    L = positive("L", L)
    A = np.asarray(amplitudes, dtype=float)
    if np.linalg.norm(A) > L:
        A = A * (L / np.linalg.norm(A))
    w = np.asarray(omegas, dtype=float)
    return DisturbanceSpec(f"sine(A={_fmt(A)},w={_fmt(w)})", SINE,
                           _params(L, {1: A, 4: w, 7: np.asarray(phases, float)}), L,
                           float(np.linalg.norm(A * w)))


def square_wave(L: float, period: float, direction=_DIAG, *, phase: float = 0.0,
                direction2=None, duty: float = 0.5) -> DisturbanceSpec:
    """Square wave of norm L: L d1 for a ``duty`` fraction of each period, then L d2 (default -d1)."""
    L = positive("L", L)
    period = positive("period", period)
    d1 = _direction(direction)
    d2 = -d1 if direction2 is None else _direction(direction2, "direction2")
    if not 0.0 <= duty <= 1.0:
        raise BadInputError(f"duty must be in [0, 1], got {duty!r}")
    tag = "" if direction2 is None else f",d2={_fmt(d2)}"
    return DisturbanceSpec(f"square(T={period:.3g},d={_fmt(d1)}{tag},ph={phase:.2g},duty={duty:.2g})",
                           SQUARE, _params(L, {1: period, 2: phase, 3: d1, 6: d2, 9: duty}), L, None)


def constant(L: float, direction=_DIAG) -> DisturbanceSpec:
    """Constant xi = L d (sliding is possible: Z must converge to -xi, so ||Z|| -> L)."""
    L = positive("L", L)
    d = _direction(direction)
    return DisturbanceSpec(f"constant(d={_fmt(d)})", SQUARE,
                           _params(L, {1: 1.0, 2: 0.0, 3: d, 6: d, 9: 1.0}), L, 0.0)


def rotating(L: float, omega: float, e1=(1.0, 0.0, 0.0), e2=(0.0, 1.0, 0.0), phase: float = 0.0) -> DisturbanceSpec:
    """Direction rotating at ``omega`` in the plane (e1, e2) with constant norm L."""
    L = positive("L", L)
    omega = positive("omega", omega)
    a = _direction(e1, "e1")
    b = np.asarray(e2, dtype=float) - a * np.dot(a, e2)
    b = _direction(b, "e2 (orthogonalised)")
    return DisturbanceSpec(f"rotate(w={omega:.3g},e1={_fmt(a)},e2={_fmt(b)})", ROTATE,
                           _params(L, {1: omega, 2: phase, 3: a, 6: b}), L, L * omega)


def random_switching(L: float, dwell: float, seed: int = 0) -> DisturbanceSpec:
    """Norm-L piecewise-constant disturbance, new random direction every ``dwell``."""
    L = positive("L", L)
    dwell = positive("dwell", dwell)
    return DisturbanceSpec(f"random(dwell={dwell:.3g},seed={int(seed)})", RANDOM,
                           _params(L, {1: dwell, 2: float(int(seed))}), L, None)


def against_Z(L: float, fallback=_DIAG) -> DisturbanceSpec:
    """State feedback xi = -L Z/||Z||."""
    L = positive("L", L)
    return DisturbanceSpec("against-Z", AGAINST_Z, _params(L, {1: _direction(fallback)}), L, None)


def along_S(L: float, fallback=_DIAG) -> DisturbanceSpec:
    """State feedback xi = +L S/||S||."""
    L = positive("L", L)
    return DisturbanceSpec("along-S", ALONG_S, _params(L, {1: _direction(fallback)}), L, None)


def p_to_vec(P) -> np.ndarray:
    """(p11, p12, p13, p22, p23, p33) of a symmetric 3x3 ``P``."""
    P = np.asarray(P, dtype=float)
    if P.shape != (3, 3) or not np.all(np.isfinite(P)):
        raise BadInputError(f"P must be a finite 3x3 matrix, got shape {P.shape}")
    return np.array([P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2]])


def against_lyapunov(L: float, P, fallback=_DIAG) -> DisturbanceSpec:
    """xi = L grad_S V/||grad_S V||: maximises dV/dt pointwise (V of the ellipsoid ``P``)."""
    L = positive("L", L)
    return DisturbanceSpec("grad-V", GRAD_V, _params(L, {1: p_to_vec(P), 7: _direction(fallback)}), L, None)


def mixed_feedback(L: float, c_s: float, c_z: float, c_d: float = 0.0, direction=_DIAG) -> DisturbanceSpec:
    """xi = L w/||w||, w = c_s S/||S|| + c_z Z/||Z|| + c_d d."""
    L = positive("L", L)
    d = _direction(direction)
    return DisturbanceSpec(f"mixed(cs={c_s:.2g},cz={c_z:.2g},cd={c_d:.2g},d={_fmt(d)})", MIXED,
                           _params(L, {1: c_s, 2: c_z, 3: c_d, 4: d}), L, None)


def rate_limited(inner: DisturbanceSpec, L_dot: float) -> DisturbanceSpec:
    """Follow ``inner`` with ||xi_dot|| <= L_dot (see module docstring)."""
    L_dot = positive("L_dot", L_dot)
    if inner.kind == RATE_LIMITED:
        inner_kind, inner_p = int(inner.params[2]), inner.params[INNER:]
        L_dot = min(L_dot, float(inner.params[1]))
    else:
        inner_kind, inner_p = inner.kind, inner.params
    if np.any(inner_p[NPARAM - INNER:] != 0):
        raise BadInputError(f"disturbance {inner.name!r} has too many parameters to be rate-limited")
    p = np.zeros(NPARAM)
    p[0], p[1], p[2] = inner.L, L_dot, inner_kind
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
    """Largest ||xi||/L - 1 over the given samples (<= rtol means the bound holds)."""
    xi = spec(t, S, Z)
    return float(np.max(np.linalg.norm(xi, axis=-1)) / spec.L - 1.0)


# --------------------------------------------------------------------------------------
# adversary search
# --------------------------------------------------------------------------------------
def _angles_to_dir(theta, phi) -> np.ndarray:
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


#: Parametrised adversary families: (parameter bounds, builder(L, x) -> spec).
ADVERSARY_FAMILIES: dict[str, tuple[list[tuple[float, float]], Callable[[float, np.ndarray], DisturbanceSpec]]] = {
    # log10 period, phase, (theta, phi) of d1 and of d2, duty
    "square": ([(-1.5, 1.3), (0.0, 1.0), (0.0, math.pi), (0.0, 2 * math.pi), (0.0, math.pi),
                (0.0, 2 * math.pi), (0.05, 0.95)],
               lambda L, x: square_wave(L, 10.0 ** x[0], _angles_to_dir(x[2], x[3]), phase=x[1],
                                        direction2=_angles_to_dir(x[4], x[5]), duty=x[6])),
    # c_s, c_z, c_d, (theta, phi) of d
    "mixed": ([(-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (0.0, math.pi), (0.0, 2 * math.pi)],
              lambda L, x: mixed_feedback(L, x[0], x[1], x[2], _angles_to_dir(x[3], x[4]))),
}


@dataclass
class AdversaryResult:
    """Best adversary found by :func:`search_adversary`."""

    best: DisturbanceSpec
    value: float
    objective: str
    family: str
    n_runs: int
    x: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {"best": self.best.name, "value": self.value, "objective": self.objective,
                "family": self.family, "n_runs": self.n_runs, "x": list(map(float, self.x))}


def search_adversary(gains, L: float, *, objective: str = "Z_norm", family: str = "square",
                     L_dot: float | None = None, P=None, budget: int = 400, seed: int = 0,
                     S0=None, Z0=None, t_final: float = 16.0, t_steady: float = 8.0,
                     dt: float = 1e-3, backend: str = "auto") -> AdversaryResult:
    """Tune a parametrised adversary to maximise a steady quantity (derivative-free, bounded budget).

    Differential evolution (:func:`scipy.optimize.differential_evolution`, ``vectorized=True``)
    over the family's box; each generation is simulated as one batch.

    Parameters
    ----------
    gains : Gains
    L : float
        Norm bound of the adversary.
    objective : {"S_norm", "Z_norm", "V"}
        Maximised quantity: steady max ||S||, ||Z||, or max V (needs ``P``).
    family : {"square", "mixed"}
        See :data:`ADVERSARY_FAMILIES`.
    L_dot : float, optional
        If given, candidates are rate limited (:func:`rate_limited`).
    budget : int
        Upper bound on the number of simulated runs.
    S0, Z0 : array_like, optional
        Initial state (default rest).

    Returns
    -------
    AdversaryResult
    """
    from scipy.optimize import differential_evolution

    from gainsynth.simulation.sliding import simulate

    if family not in ADVERSARY_FAMILIES:
        raise BadInputError(f"unknown adversary family {family!r}; known: {', '.join(sorted(ADVERSARY_FAMILIES))}")
    if objective not in ("S_norm", "Z_norm", "V"):
        raise BadInputError(f"unknown objective {objective!r}; use 'S_norm', 'Z_norm' or 'V'")
    if objective == "V" and P is None:
        raise BadInputError("objective 'V' needs P")
    L = positive("L", L)
    box, build = ADVERSARY_FAMILIES[family]
    dim = len(box)
    popsize = 6
    pop = popsize * dim
    maxiter = max(1, int(budget) // pop - 1)
    S0 = np.zeros(3) if S0 is None else np.asarray(S0, float)
    Z0 = np.zeros(3) if Z0 is None else np.asarray(Z0, float)
    count = [0]

    def make_spec(x):
        spec = build(L, x)
        return rate_limited(spec, L_dot) if L_dot is not None else spec

    def f(X):
        X = np.atleast_2d(X.T).reshape(-1, dim) if X.ndim == 2 else X[None, :]
        specs = [make_spec(x) for x in X]
        n = len(specs)
        res = simulate(gains, specs, np.tile(S0, (n, 1)), np.tile(Z0, (n, 1)), t_final=t_final,
                       dt=dt, t_steady=t_steady, pairing="zip", P=P, backend=backend)
        count[0] += n
        if objective == "S_norm":
            v = res["max_S_steady"]
        elif objective == "Z_norm":
            v = res["max_Z_steady"]
        else:
            v = _max_V_steady(res, P, specs, gains, S0, Z0, t_final, t_steady, dt, backend)
        return -np.asarray(v, float)

    out = differential_evolution(f, box, popsize=popsize, maxiter=maxiter, seed=seed, tol=0.0,
                                 vectorized=True, updating="deferred", polish=False, init="sobol")
    best = make_spec(out.x)
    return AdversaryResult(best=best, value=float(-out.fun), objective=objective, family=family,
                           n_runs=count[0], x=list(out.x))


def _max_V_steady(res, P, specs, gains, S0, Z0, t_final, t_steady, dt, backend):
    """max V over the steady window (recorded trajectory, decimated every 10 steps)."""
    from gainsynth.simulation.sliding import simulate

    n = len(specs)
    r = simulate(gains, specs, np.tile(S0, (n, 1)), np.tile(Z0, (n, 1)), t_final=t_final, dt=dt,
                 t_steady=t_steady, pairing="zip", P=P, backend=backend, record_every=10)
    tt = r.trajectory["t"]
    return np.max(r.trajectory["V"][:, tt >= t_steady], axis=1)


__all__ = [
    "DisturbanceSpec", "NPARAM", "KIND_NAMES", "REGISTRY", "available", "make", "library",
    "zero", "paper_sinusoid", "sine", "square_wave", "constant", "rotating", "random_switching",
    "against_Z", "along_S", "against_lyapunov", "mixed_feedback", "rate_limited", "evaluate",
    "p_to_vec", "grad_S_direction", "random_direction", "check_bounds",
    "search_adversary", "AdversaryResult", "ADVERSARY_FAMILIES",
]
