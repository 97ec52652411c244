"""Batched fixed-step simulation of the vector super-twisting closed loop (44).

    S' = -k1 S/||S||^(1/2) - k2 S + Z + xi,      Z' = -k3 S/||S|| - k4 S,      S, Z, xi in R^3.

Many runs (disturbances x initial states) are advanced together.  Per run only running
statistics are kept (maxima of ||S||, ||Z|| over a steady window, the Lyapunov checks of
an ellipsoid certificate, ...); the trajectory is stored only on request, decimated.

Step choice
-----------
The vector field is continuous but only Hölder-1/2 at S = 0 (the k1 term has norm
k1 ||S||^(1/2), its Jacobian grows like k1/(2 ||S||^(1/2))), and the Z equation is
discontinuous there (unit vector S/||S||).  Explicit schemes therefore lose their order near
the sliding set: explicit Euler settles on a numerical 2-cycle of amplitude
||S|| ~ (k1 h)^2/4 (the map s -> s - h k1 sqrt(s) has a super-attracting 2-cycle there) and
RK4 behaves alike, so a residual in ||S|| of that size is an artefact, not physics.  With
the paper's k1 = 30 that floor is 2e-6 at h = 1e-4, i.e. a few percent of the physical
residual (~1e-4) we need to measure, and h must be tiny.

The default method (``"implicit"``) is therefore the *implicit (backward) Euler step of the
gain terms with the disturbance explicit*, which can be solved in closed form (the
Acary-Brogliato treatment of set-valued sliding-mode terms):

    S+ = S + h(-k1 u+ sqrt(r+) - k2 S+ + Z+ + xi),   Z+ = Z + h(-k3 u+ - k4 S+),   S+ = r+ u+

gives, with w = S + h (Z + xi), a = 1 + h k2 + h^2 k4, b = h k1, c = h^2 k3,

    (a r+ + b r+^(1/2) + c) u+ = w.

If ||w|| > c then u+ = w/||w|| and r+^(1/2) is the positive root of a q^2 + b q + c = ||w||;
otherwise S+ = 0 exactly and u+ = w/c (a selection from the Filippov set, ||u+|| <= 1), i.e.
the discrete system *slides exactly*.  Sliding at step n requires
||xi_{n+1} - xi_n|| <= h k3, the discrete twin of the exact condition ||xi_dot|| <= k3, so the
scheme reproduces the finite-time-convergence verdict without a numerical chattering floor
(S is exactly 0 when the continuous system slides).  The step is L-stable, NaN-free
(no division by ||S|| anywhere) and first order; its error is governed by the slow time scales
(disturbance, Z dynamics), not by the stiff S time scale sqrt(||S||)/k1.  The disturbance is
evaluated at t_{n+1} and at the current state (S_n, Z_n) for feedback laws.

``method="rk4"`` (classical RK4, disturbance at the stage times and states) is provided to
cross-validate: both methods converge to the same values as h -> 0 (see the tests and
``docs/simulation.md`` for the measured convergence).

Backends
--------
``"numba"`` compiles the whole time loop per run (parallel over runs, ``prange``) with the
disturbance library inlined; ``"numpy"`` vectorises each step over the runs.  Both implement
the same algorithm and agree to rounding.  ``"auto"`` picks numba when importable (it was
faster in every measured configuration; see ``benchmarks/bench_sliding.py``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.gains import Gains, positive
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation.disturbances import (
    AGAINST_Z, ALONG_S, GRAD_V, INNER, MIXED, NPARAM, RANDOM, RATE_LIMITED, ROTATE, SINE, SQUARE,
    ZERO, DisturbanceSpec,
)

try:  # numba is optional at import time; the NumPy backend is always available
    import numba
    from numba import njit, prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

#: Default step (s).  See module docstring and docs/simulation.md for the dt study.
DEFAULT_DT = 5e-4
METHODS = {"implicit": 0, "rk4": 1}

# columns of the per-run statistics array
STAT_NAMES = (
    "max_S_steady", "max_Z_steady", "t_max_S_steady", "t_max_Z_steady",
    "V0", "t_enter", "max_env_excess", "t_env_excess", "V_env_excess", "env_at_excess",
    "max_V_inside", "t_max_V_inside", "max_S_inside", "max_Z_inside",
    "t_max_S_inside", "t_max_Z_inside", "max_xi", "max_xi_rate", "nan_step",
    "max_S", "max_Z", "mean_S_steady",
)
NSTAT = len(STAT_NAMES)
_C = {n: i for i, n in enumerate(STAT_NAMES)}


# --------------------------------------------------------------------------------------
# Lyapunov function of the attractive ellipsoid
# --------------------------------------------------------------------------------------
def validate_P(P) -> np.ndarray:
    """Symmetric 3x3 P with V = zeta^T (P (x) I3) zeta positive definite in (S, Z).

    Either P > 0, or the 2-state form: zero S row/column and P > 0 on the
    (S/||S||^(1/2), Z) block.  Raises BadInputError otherwise.
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (3, 3) or not np.all(np.isfinite(P)):
        raise BadInputError(f"P must be a finite 3x3 matrix, got shape {P.shape}")
    if not np.allclose(P, P.T, rtol=1e-12, atol=0):
        raise BadInputError("P must be symmetric")
    two_state = not np.any(P[1, :]) and not np.any(P[:, 1])
    Pred = P[np.ix_((0, 2), (0, 2))] if two_state else P
    if np.min(np.linalg.eigvalsh(Pred)) <= 0:
        raise BadInputError("P must be positive definite (or, for the 2-state form with a zero "
                            "S row/column, positive definite on the (S/||S||^(1/2), Z) block)")
    return 0.5 * (P + P.T)


def lyapunov_V(P, S, Z) -> np.ndarray:
    """V(S, Z) = zeta^T (P ⊗ I3) zeta, zeta = [S/||S||^(1/2); S; Z] (batched, finite at S = 0).

    Parameters
    ----------
    P : array_like, shape (3, 3)
    S, Z : array_like, shape (..., 3)
    """
    p11, p12, p13, p22, p23, p33 = dist.p_to_vec(P)
    S = np.asarray(S, dtype=float)
    Z = np.asarray(Z, dtype=float)
    r = np.linalg.norm(S, axis=-1)
    q = np.sqrt(r)
    c = np.sum(S * Z, axis=-1)
    c_over_q = np.where(r > 0, c / np.where(r > 0, q, 1.0), 0.0)
    return (p11 * r + 2 * p12 * r * q + 2 * p13 * c_over_q + p22 * r * r + 2 * p23 * c
            + p33 * np.sum(Z * Z, axis=-1))


def scale_to_level(P, S_dir, Z_dir, level: float = 1.0) -> np.ndarray:
    """Scale t > 0 with V(t S_dir, t Z_dir) = level, per row (ray scaling, vectorised).

    Along a ray V(t) = t alpha + 2 t^(3/2) beta + t^2 gamma with alpha, gamma > 0 for P > 0,
    so V(0) = 0 < level < V(inf); the crossing is bracketed and found by bisection in log t
    (relative accuracy ~1e-15).  Rows with S_dir = Z_dir = 0 raise :class:`BadInputError`.
    """
    Pm = np.asarray(P, dtype=float)
    S_dir = np.atleast_2d(np.asarray(S_dir, dtype=float))
    Z_dir = np.atleast_2d(np.asarray(Z_dir, dtype=float))
    if np.any(np.linalg.norm(S_dir, axis=-1) + np.linalg.norm(Z_dir, axis=-1) == 0):
        raise BadInputError("cannot scale the zero state to a level set")
    lo = np.full(S_dir.shape[0], -80.0)
    hi = np.full(S_dir.shape[0], 80.0)
    for _ in range(120):
        mid = 0.5 * (lo + hi)
        t = np.exp(mid)[:, None]
        below = lyapunov_V(Pm, t * S_dir, t * Z_dir) < level
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.exp(0.5 * (lo + hi))


# --------------------------------------------------------------------------------------
# result container
# --------------------------------------------------------------------------------------
@dataclass
class SimulationResult:
    """Per-run statistics of one batch.

    Attributes
    ----------
    labels : list of str
        ``"<disturbance> | x0#j"`` per run.
    dist_index, state_index : ndarray of int
        Which disturbance / initial state each run used.
    S0, Z0, S_final, Z_final : ndarray, shape (N, 3)
    stats : dict of str -> ndarray, shape (N,)
        See :data:`STAT_NAMES`.  ``t_enter`` is -1 for runs that never entered {V <= level};
        ``nan_step`` is -1 unless the state became non-finite.  Inside-ellipsoid and
        envelope columns are NaN/-inf when no ``P`` was given.
    dt, t_final, t_steady : float
    method, backend : str
    wall_time : float
        Seconds spent in the integrator (compilation excluded when cached).
    trajectory : dict or None
        ``{"t": (K,), "S": (N, K, 3), "Z": (N, K, 3), "V": (N, K)}`` if recorded.
    """

    labels: list[str]
    dist_index: np.ndarray
    state_index: np.ndarray
    S0: np.ndarray
    Z0: np.ndarray
    S_final: np.ndarray
    Z_final: np.ndarray
    stats: dict
    dt: float
    t_final: float
    t_steady: float
    method: str
    backend: str
    wall_time: float
    disturbances: list = field(default_factory=list, repr=False)
    trajectory: dict | None = None

    @property
    def n_runs(self) -> int:
        return len(self.labels)

    @property
    def n_steps(self) -> int:
        return int(round(self.t_final / self.dt))

    @property
    def state_steps(self) -> int:
        """Runs x steps advanced."""
        return self.n_runs * self.n_steps

    def __getitem__(self, name: str) -> np.ndarray:
        return self.stats[name]


# --------------------------------------------------------------------------------------
# numba backend
# --------------------------------------------------------------------------------------
if HAVE_NUMBA:
    _jit = njit(cache=True, fastmath=False, nogil=True)

    @_jit
    def _splitmix(x):
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))

    @_jit
    def _unit3(x0, x1, x2, f0, f1, f2):
        n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        if n > 0.0:
            return x0 / n, x1 / n, x2 / n
        return f0, f1, f2

    @_jit
    def _xi_basic(kind, p, o, t, s0, s1, s2, z0, z1, z2):
        L = p[o]
        if kind == SINE:
            return (p[o + 1] * math.sin(p[o + 4] * t + p[o + 7]),
                    p[o + 2] * math.sin(p[o + 5] * t + p[o + 8]),
                    p[o + 3] * math.sin(p[o + 6] * t + p[o + 9]))
        if kind == SQUARE:
            x = t / p[o + 1] + p[o + 2]
            frac = x - math.floor(x)
            if frac < p[o + 9]:
                return L * p[o + 3], L * p[o + 4], L * p[o + 5]
            return L * p[o + 6], L * p[o + 7], L * p[o + 8]
        if kind == ROTATE:
            th = p[o + 1] * t + p[o + 2]
            c = math.cos(th)
            s = math.sin(th)
            return (L * (c * p[o + 3] + s * p[o + 6]), L * (c * p[o + 4] + s * p[o + 7]),
                    L * (c * p[o + 5] + s * p[o + 8]))
        if kind == RANDOM:
            seg = np.int64(math.floor(t / p[o + 1]))
            seed = np.int64(p[o + 2])
            key = np.uint64(seed) * np.uint64(0x100000001B3) + np.uint64(seg)
            h1 = _splitmix(key)
            h2 = _splitmix(h1)
            u1 = np.float64(h1 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            u2 = np.float64(h2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            zc = 2.0 * u1 - 1.0
            rho = math.sqrt(max(0.0, 1.0 - zc * zc))
            phi = 2.0 * math.pi * u2
            return L * rho * math.cos(phi), L * rho * math.sin(phi), L * zc
        if kind == AGAINST_Z:
            u0, u1_, u2_ = _unit3(z0, z1, z2, -p[o + 1], -p[o + 2], -p[o + 3])
            return -L * u0, -L * u1_, -L * u2_
        if kind == ALONG_S:
            u0, u1_, u2_ = _unit3(s0, s1, s2, p[o + 1], p[o + 2], p[o + 3])
            return L * u0, L * u1_, L * u2_
        if kind == GRAD_V:
            r = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
            if r > 0.0:
                q = math.sqrt(r)
                v0, v1, v2 = s0 / r, s1 / r, s2 / r
                a = v0 * z0 + v1 * z1 + v2 * z2
                cu = p[o + 1] * q + 3.0 * p[o + 2] * r + 2.0 * p[o + 4] * r * q - p[o + 3] * a
                cz = 2.0 * (p[o + 3] + p[o + 5] * q)
                g0, g1, g2 = cu * v0 + cz * z0, cu * v1 + cz * z1, cu * v2 + cz * z2
            else:
                g0, g1, g2 = 0.0, 0.0, 0.0
            u0, u1_, u2_ = _unit3(g0, g1, g2, p[o + 7], p[o + 8], p[o + 9])
            return L * u0, L * u1_, L * u2_
        if kind == MIXED:
            a0, a1, a2 = _unit3(s0, s1, s2, 0.0, 0.0, 0.0)
            b0, b1, b2 = _unit3(z0, z1, z2, 0.0, 0.0, 0.0)
            w0 = p[o + 1] * a0 + p[o + 2] * b0 + p[o + 3] * p[o + 4]
            w1 = p[o + 1] * a1 + p[o + 2] * b1 + p[o + 3] * p[o + 5]
            w2 = p[o + 1] * a2 + p[o + 2] * b2 + p[o + 3] * p[o + 6]
            u0, u1_, u2_ = _unit3(w0, w1, w2, p[o + 4], p[o + 5], p[o + 6])
            return L * u0, L * u1_, L * u2_
        return 0.0, 0.0, 0.0

    @_jit
    def _f(k1, k2, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2):
        r = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if r > 0.0:
            g = k1 / math.sqrt(r)
            e = k3 / r
        else:
            g = 0.0
            e = 0.0
        return (-(g + k2) * s0 + z0 + x0, -(g + k2) * s1 + z1 + x1, -(g + k2) * s2 + z2 + x2,
                -(e + k4) * s0, -(e + k4) * s1, -(e + k4) * s2)

    @_jit
    def _V6(Pv, s0, s1, s2, z0, z1, z2):
        return _V6r(Pv, math.sqrt(s0 * s0 + s1 * s1 + s2 * s2), s0, s1, s2, z0, z1, z2)

    @_jit
    def _V6r(Pv, r, s0, s1, s2, z0, z1, z2):
        q = math.sqrt(r)
        c = s0 * z0 + s1 * z1 + s2 * z2
        coq = c / q if r > 0.0 else 0.0
        return (Pv[0] * r + 2.0 * Pv[1] * r * q + 2.0 * Pv[2] * coq + Pv[3] * r * r
                + 2.0 * Pv[4] * c + Pv[5] * (z0 * z0 + z1 * z1 + z2 * z2))

    @_jit
    def _one_run(method, k1, k2, k3, k4, S0, Z0, kind, p, dt, nsteps, i_steady, Pv, has_P,
                 level, gamma, beta, use_env, st, Sf, Zf, rec_every, recS, recZ, recV):
        s0, s1, s2 = S0[0], S0[1], S0[2]
        z0, z1, z2 = Z0[0], Z0[1], Z0[2]
        ratelim = kind == RATE_LIMITED
        if ratelim:
            ikind = np.int64(p[2])
            ld = p[1]
            x0, x1, x2 = _xi_basic(ikind, p, INNER, 0.0, s0, s1, s2, z0, z1, z2)
        else:
            ikind = kind
            ld = 0.0
            x0, x1, x2 = _xi_basic(kind, p, 0, 0.0, s0, s1, s2, z0, z1, z2)
        px0, px1, px2 = x0, x1, x2
        h = dt
        # phasor rotations for SINE / ROTATE (see the disturbance evaluation below)
        om0 = p[4] if kind == SINE else p[1]
        rc0, rs0 = math.cos(om0 * h), math.sin(om0 * h)
        rc1, rs1 = math.cos(p[5] * h), math.sin(p[5] * h)
        rc2, rs2 = math.cos(p[6] * h), math.sin(p[6] * h)
        sn0 = cn0 = sn1 = cn1 = sn2 = cn2 = 0.0
        last_seg = -1.0
        a_ = 1.0 + h * k2 + h * h * k4
        b_ = h * k1
        c_ = h * h * k3
        inv_h = 1.0 / h
        for j in range(NSTAT):
            st[j] = 0.0
        st[4] = math.nan
        st[5] = -1.0
        st[6] = -math.inf
        st[7] = math.nan
        st[8] = math.nan
        st[9] = math.nan
        st[10] = -math.inf
        st[11] = math.nan
        st[12] = -math.inf
        st[13] = -math.inf
        st[14] = math.nan
        st[15] = math.nan
        st[18] = -1.0
        ratio = beta / gamma if gamma > 0.0 else 0.0
        decay = math.exp(-gamma * h) if gamma > 0.0 else 1.0
        inside = False
        V0 = 0.0
        if has_P:
            V0 = _V6(Pv, s0, s1, s2, z0, z1, z2)
            st[4] = V0
            if V0 <= level:
                inside = True
                st[5] = 0.0
                st[10] = V0 / level - 1.0
                st[11] = 0.0
                r0 = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
                st[12] = r0
                st[13] = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
                st[14] = 0.0
                st[15] = 0.0
        eterm = V0 - ratio
        nsum = 0
        ssum = 0.0
        maxS = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        maxZ = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        irec = 0
        for n in range(nsteps):
            t = n * h
            t1 = (n + 1) * h
            # ---- disturbance -------------------------------------------------------
            if ratelim:
                g0, g1, g2 = _xi_basic(ikind, p, INNER, t1, s0, s1, s2, z0, z1, z2)
                d0, d1, d2 = g0 - x0, g1 - x1, g2 - x2
                nd = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                lim = h * ld
                if nd > lim:
                    f = lim / nd
                    d0, d1, d2 = d0 * f, d1 * f, d2 * f
                x0, x1, x2 = x0 + d0, x1 + d1, x2 + d2
            elif method == 0:
                if kind == SINE:
                    # phasor recurrence sin/cos(w t + phase) -> (w (t + h) + phase), resynchronised
                    # exactly every 1024 steps (drift ~1e-13), instead of 3 sin() per step
                    if (n & 1023) == 0:
                        ph0 = p[4] * t1 + p[7]
                        ph1 = p[5] * t1 + p[8]
                        ph2 = p[6] * t1 + p[9]
                        sn0, cn0 = math.sin(ph0), math.cos(ph0)
                        sn1, cn1 = math.sin(ph1), math.cos(ph1)
                        sn2, cn2 = math.sin(ph2), math.cos(ph2)
                    else:
                        sn0, cn0 = sn0 * rc0 + cn0 * rs0, cn0 * rc0 - sn0 * rs0
                        sn1, cn1 = sn1 * rc1 + cn1 * rs1, cn1 * rc1 - sn1 * rs1
                        sn2, cn2 = sn2 * rc2 + cn2 * rs2, cn2 * rc2 - sn2 * rs2
                    x0, x1, x2 = p[1] * sn0, p[2] * sn1, p[3] * sn2
                elif kind == ROTATE:
                    if (n & 1023) == 0:
                        ph0 = p[1] * t1 + p[2]
                        sn0, cn0 = math.sin(ph0), math.cos(ph0)
                    else:
                        sn0, cn0 = sn0 * rc0 + cn0 * rs0, cn0 * rc0 - sn0 * rs0
                    x0 = p[0] * (cn0 * p[3] + sn0 * p[6])
                    x1 = p[0] * (cn0 * p[4] + sn0 * p[7])
                    x2 = p[0] * (cn0 * p[5] + sn0 * p[8])
                elif kind == RANDOM:
                    seg = math.floor(t1 / p[1])
                    if seg != last_seg:
                        last_seg = seg
                        x0, x1, x2 = _xi_basic(kind, p, 0, t1, s0, s1, s2, z0, z1, z2)
                else:
                    x0, x1, x2 = _xi_basic(kind, p, 0, t1, s0, s1, s2, z0, z1, z2)
            # ---- step ----------------------------------------------------------------
            if method == 0:
                w0 = s0 + h * (z0 + x0)
                w1 = s1 + h * (z1 + x1)
                w2 = s2 + h * (z2 + x2)
                nw = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
                if nw > c_:
                    e = nw - c_
                    q = 2.0 * e / (b_ + math.sqrt(b_ * b_ + 4.0 * a_ * e))
                    rr = q * q
                    u0, u1, u2 = w0 / nw, w1 / nw, w2 / nw
                    s0, s1, s2 = rr * u0, rr * u1, rr * u2
                    z0 = z0 - h * (k3 * u0 + k4 * s0)
                    z1 = z1 - h * (k3 * u1 + k4 * s1)
                    z2 = z2 - h * (k3 * u2 + k4 * s2)
                else:
                    s0, s1, s2 = 0.0, 0.0, 0.0
                    z0, z1, z2 = z0 - w0 * inv_h, z1 - w1 * inv_h, z2 - w2 * inv_h
            else:
                th = t + 0.5 * h
                if not ratelim:
                    x0, x1, x2 = _xi_basic(kind, p, 0, t, s0, s1, s2, z0, z1, z2)
                a0, a1, a2, a3, a4, a5 = _f(k1, k2, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2)
                ys0, ys1, ys2 = s0 + 0.5 * h * a0, s1 + 0.5 * h * a1, s2 + 0.5 * h * a2
                yz0, yz1, yz2 = z0 + 0.5 * h * a3, z1 + 0.5 * h * a4, z2 + 0.5 * h * a5
                if not ratelim:
                    x0, x1, x2 = _xi_basic(kind, p, 0, th, ys0, ys1, ys2, yz0, yz1, yz2)
                b0, b1, b2, b3, b4, b5 = _f(k1, k2, k3, k4, ys0, ys1, ys2, yz0, yz1, yz2, x0, x1, x2)
                ys0, ys1, ys2 = s0 + 0.5 * h * b0, s1 + 0.5 * h * b1, s2 + 0.5 * h * b2
                yz0, yz1, yz2 = z0 + 0.5 * h * b3, z1 + 0.5 * h * b4, z2 + 0.5 * h * b5
                if not ratelim:
                    x0, x1, x2 = _xi_basic(kind, p, 0, th, ys0, ys1, ys2, yz0, yz1, yz2)
                c0, c1, c2, c3, c4, c5 = _f(k1, k2, k3, k4, ys0, ys1, ys2, yz0, yz1, yz2, x0, x1, x2)
                ys0, ys1, ys2 = s0 + h * c0, s1 + h * c1, s2 + h * c2
                yz0, yz1, yz2 = z0 + h * c3, z1 + h * c4, z2 + h * c5
                if not ratelim:
                    x0, x1, x2 = _xi_basic(kind, p, 0, t1, ys0, ys1, ys2, yz0, yz1, yz2)
                e0, e1, e2, e3, e4, e5 = _f(k1, k2, k3, k4, ys0, ys1, ys2, yz0, yz1, yz2, x0, x1, x2)
                s0 += h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + e0)
                s1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + e1)
                s2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + e2)
                z0 += h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + e3)
                z1 += h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + e4)
                z2 += h / 6.0 * (a5 + 2.0 * b5 + 2.0 * c5 + e5)
            # ---- disturbance diagnostics ---------------------------------------------
            xn = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            if xn > st[16]:
                st[16] = xn
            dxn = math.sqrt((x0 - px0) ** 2 + (x1 - px1) ** 2 + (x2 - px2) ** 2) * inv_h
            if dxn > st[17]:
                st[17] = dxn
            px0, px1, px2 = x0, x1, x2
            # ---- statistics ------------------------------------------------------------
            rS = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
            rZ = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
            if not (math.isfinite(rS) and math.isfinite(rZ)):
                st[18] = n + 1
                break
            if rS > maxS:
                maxS = rS
            if rZ > maxZ:
                maxZ = rZ
            if n + 1 >= i_steady:
                if rS > st[0]:
                    st[0] = rS
                    st[2] = t1
                if rZ > st[1]:
                    st[1] = rZ
                    st[3] = t1
                ssum += rS
                nsum += 1
            V = 0.0
            if has_P:
                V = _V6r(Pv, rS, s0, s1, s2, z0, z1, z2)
                if inside:
                    ex = V / level - 1.0
                    if ex > st[10]:
                        st[10] = ex
                        st[11] = t1
                    if rS > st[12]:
                        st[12] = rS
                        st[14] = t1
                    if rZ > st[13]:
                        st[13] = rZ
                        st[15] = t1
                else:
                    eterm *= decay
                    if use_env:
                        env = ratio + eterm
                        ex = V / env - 1.0
                        if ex > st[6]:
                            st[6] = ex
                            st[7] = t1
                            st[8] = V
                            st[9] = env
                    if V <= level:
                        inside = True
                        st[5] = t1
                        st[10] = V / level - 1.0
                        st[11] = t1
                        st[12] = rS
                        st[13] = rZ
                        st[14] = t1
                        st[15] = t1
            if rec_every > 0 and (n + 1) % rec_every == 0 and irec < recS.shape[0]:
                recS[irec, 0], recS[irec, 1], recS[irec, 2] = s0, s1, s2
                recZ[irec, 0], recZ[irec, 1], recZ[irec, 2] = z0, z1, z2
                recV[irec] = V
                irec += 1
        st[19] = maxS
        st[20] = maxZ
        st[21] = ssum / nsum if nsum > 0 else math.nan
        Sf[0], Sf[1], Sf[2] = s0, s1, s2
        Zf[0], Zf[1], Zf[2] = z0, z1, z2

    @njit(cache=True, parallel=True, nogil=True)
    def _batch_numba(method, k, S0, Z0, kinds, params, dt, nsteps, i_steady, Pv, has_P, level,
                     gamma, beta, use_env, stats, Sf, Zf, rec_every, recS, recZ, recV):
        for i in prange(S0.shape[0]):
            _one_run(method, k[0], k[1], k[2], k[3], S0[i], Z0[i], kinds[i], params[i], dt, nsteps,
                     i_steady, Pv, has_P, level, gamma, beta, use_env, stats[i], Sf[i], Zf[i],
                     rec_every, recS[i], recZ[i], recV[i])


# --------------------------------------------------------------------------------------
# NumPy backend (reference implementation, vectorised over runs)
# --------------------------------------------------------------------------------------
def _xi_numpy(kinds, params, t, S, Z, groups):
    xi = np.zeros_like(S)
    for kind, idx, off in groups:
        xi[idx] = dist.evaluate(kind, params[idx, off:off + INNER if off else NPARAM], np.full(len(idx), t),
                                S[idx], Z[idx])
    return xi


def _f_numpy(k, S, Z, xi):
    k1, k2, k3, k4 = k
    r = np.linalg.norm(S, axis=-1, keepdims=True)
    ok = r > 0
    rs = np.where(ok, r, 1.0)
    g = np.where(ok, k1 / np.sqrt(rs), 0.0)
    e = np.where(ok, k3 / rs, 0.0)
    return -(g + k2) * S + Z + xi, -(e + k4) * S


def _batch_numpy(method, k, S0, Z0, kinds, params, dt, nsteps, i_steady, Pv, has_P, level, gamma,
                 beta, use_env, stats, Sf, Zf, rec_every, recS, recZ, recV):
    k1, k2, k3, k4 = k
    N = S0.shape[0]
    S, Z = S0.copy(), Z0.copy()
    ratelim = kinds == RATE_LIMITED
    inner = np.where(ratelim, params[:, 2].astype(np.int64), kinds)
    groups = [(int(kd), np.flatnonzero((inner == kd) & (ratelim == rl)), INNER if rl else 0)
              for kd in np.unique(inner) for rl in (False, True)
              if np.any((inner == kd) & (ratelim == rl))]
    x = _xi_numpy(kinds, params, 0.0, S, Z, groups)
    px = x.copy()
    ld = params[:, 1:2]
    h = dt
    a_, b_, c_ = 1.0 + h * k2 + h * h * k4, h * k1, h * h * k3
    st = stats
    st[:] = 0.0
    st[:, _C["V0"]] = np.nan
    st[:, _C["t_enter"]] = -1.0
    for name in ("max_env_excess", "max_V_inside", "max_S_inside", "max_Z_inside"):
        st[:, _C[name]] = -np.inf
    for name in ("t_env_excess", "V_env_excess", "env_at_excess", "t_max_V_inside",
                 "t_max_S_inside", "t_max_Z_inside"):
        st[:, _C[name]] = np.nan
    st[:, _C["nan_step"]] = -1.0
    inside = np.zeros(N, bool)
    ratio = beta / gamma if gamma > 0 else 0.0
    decay = math.exp(-gamma * h) if gamma > 0 else 1.0
    P = None
    if has_P:
        P = np.array([[Pv[0], Pv[1], Pv[2]], [Pv[1], Pv[3], Pv[4]], [Pv[2], Pv[4], Pv[5]]])
        V0 = lyapunov_V(P, S, Z)
        st[:, _C["V0"]] = V0
        inside = V0 <= level
        ii = np.flatnonzero(inside)
        st[ii, _C["t_enter"]] = 0.0
        st[ii, _C["max_V_inside"]] = V0[ii] / level - 1.0
        st[ii, _C["t_max_V_inside"]] = 0.0
        st[ii, _C["max_S_inside"]] = np.linalg.norm(S[ii], axis=-1)
        st[ii, _C["max_Z_inside"]] = np.linalg.norm(Z[ii], axis=-1)
        st[ii, _C["t_max_S_inside"]] = 0.0
        st[ii, _C["t_max_Z_inside"]] = 0.0
        eterm = V0 - ratio
    maxS = np.linalg.norm(S, axis=-1)
    maxZ = np.linalg.norm(Z, axis=-1)
    ssum = np.zeros(N)
    nsum = 0
    alive = np.ones(N, bool)
    irec = 0

    def upd(col, tcol, val, t, mask=None):
        m = val > st[:, col]
        if mask is not None:
            m &= mask
        st[m, col] = val[m]
        if tcol is not None:
            st[m, tcol] = t

    for n in range(nsteps):
        t, t1 = n * h, (n + 1) * h
        if np.any(ratelim):
            g = _xi_numpy(kinds, params, t1, S, Z, groups)
            d = g - x
            nd = np.linalg.norm(d, axis=-1, keepdims=True)
            lim = h * ld
            d = np.where(nd > lim, d * (lim / np.where(nd > 0, nd, 1.0)), d)
            x = np.where(ratelim[:, None], x + d, x)
        if method == 0:
            if not np.all(ratelim):
                xn = _xi_numpy(kinds, params, t1, S, Z, groups)
                x = np.where(ratelim[:, None], x, xn)
            w = S + h * (Z + x)
            nw = np.linalg.norm(w, axis=-1, keepdims=True)
            e = nw - c_
            slide = e <= 0
            e = np.maximum(e, 0.0)
            q = 2.0 * e / (b_ + np.sqrt(b_ * b_ + 4.0 * a_ * e))
            u = w / np.where(slide, 1.0, nw)
            Snew = np.where(slide, 0.0, q * q * u)
            Z = np.where(slide, Z - w / h, Z - h * (k3 * u + k4 * Snew))
            S = Snew
        else:
            def xi_at(tt, SS, ZZ):
                if np.all(ratelim):
                    return x
                xn = _xi_numpy(kinds, params, tt, SS, ZZ, groups)
                return np.where(ratelim[:, None], x, xn)
            xa = xi_at(t, S, Z)
            aS, aZ = _f_numpy(k, S, Z, xa)
            xb = xi_at(t + h / 2, S + h / 2 * aS, Z + h / 2 * aZ)
            bS, bZ = _f_numpy(k, S + h / 2 * aS, Z + h / 2 * aZ, xb)
            xc = xi_at(t + h / 2, S + h / 2 * bS, Z + h / 2 * bZ)
            cS, cZ = _f_numpy(k, S + h / 2 * bS, Z + h / 2 * bZ, xc)
            xe = xi_at(t1, S + h * cS, Z + h * cZ)
            eS, eZ = _f_numpy(k, S + h * cS, Z + h * cZ, xe)
            S = S + h / 6 * (aS + 2 * bS + 2 * cS + eS)
            Z = Z + h / 6 * (aZ + 2 * bZ + 2 * cZ + eZ)
            x = xe
        xn_ = np.linalg.norm(x, axis=-1)
        upd(_C["max_xi"], None, xn_, t1, alive)
        upd(_C["max_xi_rate"], None, np.linalg.norm(x - px, axis=-1) / h, t1, alive)
        px = x.copy()
        rS = np.linalg.norm(S, axis=-1)
        rZ = np.linalg.norm(Z, axis=-1)
        bad = alive & ~(np.isfinite(rS) & np.isfinite(rZ))
        if np.any(bad):
            st[bad, _C["nan_step"]] = n + 1
            alive &= ~bad
            S[bad] = 0.0
            Z[bad] = 0.0
        maxS = np.where(alive, np.maximum(maxS, rS), maxS)
        maxZ = np.where(alive, np.maximum(maxZ, rZ), maxZ)
        if n + 1 >= i_steady:
            upd(_C["max_S_steady"], _C["t_max_S_steady"], rS, t1, alive)
            upd(_C["max_Z_steady"], _C["t_max_Z_steady"], rZ, t1, alive)
            ssum += np.where(alive, rS, 0.0)
            nsum += 1
        V = np.zeros(N)
        if has_P:
            V = lyapunov_V(P, S, Z)
            ins = inside & alive
            upd(_C["max_V_inside"], _C["t_max_V_inside"], V / level - 1.0, t1, ins)
            upd(_C["max_S_inside"], _C["t_max_S_inside"], rS, t1, ins)
            upd(_C["max_Z_inside"], _C["t_max_Z_inside"], rZ, t1, ins)
            out = ~inside & alive
            eterm = np.where(out, eterm * decay, eterm)
            if use_env:
                env = ratio + eterm
                ex = V / env - 1.0
                m = out & (ex > st[:, _C["max_env_excess"]])
                st[m, _C["max_env_excess"]] = ex[m]
                st[m, _C["t_env_excess"]] = t1
                st[m, _C["V_env_excess"]] = V[m]
                st[m, _C["env_at_excess"]] = env[m]
            enter = out & (V <= level)
            if np.any(enter):
                inside = inside | enter
                st[enter, _C["t_enter"]] = t1
                st[enter, _C["max_V_inside"]] = V[enter] / level - 1.0
                st[enter, _C["t_max_V_inside"]] = t1
                st[enter, _C["max_S_inside"]] = rS[enter]
                st[enter, _C["max_Z_inside"]] = rZ[enter]
                st[enter, _C["t_max_S_inside"]] = t1
                st[enter, _C["t_max_Z_inside"]] = t1
        if rec_every > 0 and (n + 1) % rec_every == 0 and irec < recS.shape[1]:
            recS[:, irec], recZ[:, irec], recV[:, irec] = S, Z, V
            irec += 1
    st[:, _C["max_S"]] = maxS
    st[:, _C["max_Z"]] = maxZ
    st[:, _C["mean_S_steady"]] = ssum / nsum if nsum else np.nan
    Sf[:], Zf[:] = S, Z


# --------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------
def _as_states(X, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != 3:
        raise BadInputError(f"{name} must have shape (3,) or (m, 3), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise BadInputError(f"{name} must be finite")
    return X


def resolve_backend(backend: str) -> str:
    """``"auto"`` -> ``"numba"`` if available else ``"numpy"``; validates the name."""
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "numpy"
    if backend not in ("numba", "numpy"):
        raise BadInputError(f"unknown backend {backend!r}; use 'auto', 'numba' or 'numpy'")
    if backend == "numba" and not HAVE_NUMBA:
        raise BadInputError("backend 'numba' requested but numba is not installed")
    return backend


def simulate(gains: Gains, disturbances: DisturbanceSpec | Sequence[DisturbanceSpec], S0, Z0=None, *,
             t_final: float = 20.0, dt: float = DEFAULT_DT, t_steady: float | None = None,
             pairing: str = "product", P=None, level: float = 1.0, gamma: float | None = None,
             beta: float | None = None, method: str = "implicit", backend: str = "auto",
             record_every: int = 0) -> SimulationResult:
    """Simulate (44) for a batch of (disturbance, initial state) runs.

    Parameters
    ----------
    gains : Gains
    disturbances : DisturbanceSpec or sequence of them
    S0, Z0 : array_like, shape (3,) or (m, 3)
        Initial states (``Z0`` defaults to zeros like ``S0``).
    t_final : float
        Horizon (s); ``round(t_final/dt)`` steps are taken.
    dt : float
        Fixed step (default :data:`DEFAULT_DT`).
    t_steady : float, optional
        Start of the steady window for ``max_S_steady``/``max_Z_steady`` (default
        ``t_final/2``).
    pairing : {"product", "zip"}
        ``"product"``: every disturbance with every initial state (n_d * m runs, disturbance
        major); ``"zip"``: run i uses disturbance i and state i.
    P : array_like, shape (3, 3), optional
        Ellipsoid certificate: enables V(t) tracking, entry time into {V <= level},
        invariance and (with ``gamma``) envelope statistics.
    level : float
        Level of the invariant set {V <= level}.
    gamma, beta : float, optional
        Lemma 1 envelope V(t) <= e^{-gamma t} V0 + beta/gamma (1 - e^{-gamma t}), tracked
        while the run is outside {V <= level} (``beta`` defaults to ``gamma*level``).
    method : {"implicit", "rk4"}
        See the module docstring.
    backend : {"auto", "numba", "numpy"}
    record_every : int
        If > 0, store S, Z, V every ``record_every`` steps (memory N * K * 7 floats).

    Returns
    -------
    SimulationResult
    """
    if not isinstance(gains, Gains):
        raise BadInputError(f"gains must be a Gains instance, got {type(gains).__name__}")
    if isinstance(disturbances, DisturbanceSpec):
        disturbances = [disturbances]
    disturbances = list(disturbances)
    if not disturbances or not all(isinstance(d, DisturbanceSpec) for d in disturbances):
        raise BadInputError("disturbances must be a non-empty sequence of DisturbanceSpec")
    S0 = _as_states(S0, "S0")
    Z0 = np.zeros_like(S0) if Z0 is None else _as_states(Z0, "Z0")
    if Z0.shape != S0.shape:
        raise BadInputError(f"S0 and Z0 must have the same shape, got {S0.shape} and {Z0.shape}")
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    nsteps = int(round(t_final / dt))
    if nsteps < 1:
        raise BadInputError("t_final must be at least one step")
    t_steady = 0.5 * t_final if t_steady is None else float(t_steady)
    if not 0.0 <= t_steady <= t_final:
        raise BadInputError(f"t_steady must be in [0, t_final], got {t_steady!r}")
    i_steady = int(math.ceil(t_steady / dt - 1e-9))
    if method not in METHODS:
        raise BadInputError(f"unknown method {method!r}; use one of {sorted(METHODS)}")
    backend = resolve_backend(backend)
    m = S0.shape[0]
    nd = len(disturbances)
    if pairing == "product":
        di = np.repeat(np.arange(nd), m)
        si = np.tile(np.arange(m), nd)
    elif pairing == "zip":
        if nd != m:
            raise BadInputError(f"pairing='zip' needs as many disturbances as states ({nd} != {m})")
        di = si = np.arange(m)
    else:
        raise BadInputError(f"unknown pairing {pairing!r}; use 'product' or 'zip'")
    N = di.size
    kinds = np.array([disturbances[i].kind for i in di], dtype=np.int64)
    params = np.ascontiguousarray(np.stack([disturbances[i].params for i in di]))
    S0r = np.ascontiguousarray(S0[si])
    Z0r = np.ascontiguousarray(Z0[si])
    has_P = P is not None
    Pv = dist.p_to_vec(P) if has_P else np.zeros(6)
    if has_P:
        validate_P(P)
    level = positive("level", level)
    use_env = gamma is not None
    g = positive("gamma", gamma) if use_env else 0.0
    b = (g * level if beta is None else positive("beta", beta)) if use_env else 0.0
    K = nsteps // record_every if record_every > 0 else 0
    recS = np.zeros((N, K, 3))
    recZ = np.zeros((N, K, 3))
    recV = np.zeros((N, K))
    stats = np.zeros((N, NSTAT))
    Sf = np.zeros((N, 3))
    Zf = np.zeros((N, 3))
    k = np.array(gains.as_tuple())
    fn = _batch_numba if backend == "numba" else _batch_numpy
    t0 = time.perf_counter()
    fn(METHODS[method], k, S0r, Z0r, kinds, params, dt, nsteps, i_steady, Pv, has_P, level, g, b,
       use_env, stats, Sf, Zf, int(record_every), recS, recZ, recV)
    wall = time.perf_counter() - t0
    labels = [f"{disturbances[d].name} | x0#{s}" for d, s in zip(di, si)]
    traj = None
    if K:
        traj = {"t": dt * record_every * np.arange(1, K + 1), "S": recS, "Z": recZ,
                "V": recV if has_P else None}
    return SimulationResult(labels=labels, dist_index=di, state_index=si, S0=S0r, Z0=Z0r,
                            S_final=Sf, Z_final=Zf, stats={n: stats[:, i] for i, n in enumerate(STAT_NAMES)},
                            dt=dt, t_final=nsteps * dt, t_steady=t_steady, method=method,
                            backend=backend, wall_time=wall, disturbances=disturbances, trajectory=traj)


def warmup() -> None:
    """Compile (or load from cache) the numba kernels for both methods."""
    if not HAVE_NUMBA:
        return
    g = Gains(1.0, 0.0, 1.0, 0.0)
    for method in METHODS:
        simulate(g, dist.zero(1.0), np.ones(3), t_final=2e-3, dt=1e-3, method=method, P=np.eye(3),
                 gamma=1.0, record_every=1)


def naive_step_loop(gains: Gains, disturbance: DisturbanceSpec, S0, Z0, *, t_final: float,
                    dt: float = DEFAULT_DT) -> tuple[np.ndarray, np.ndarray, float]:
    """Reference per-step pure-Python loop for ONE state (implicit step, closed_loop-free).

    Used only by the benchmark and a consistency test.  Returns (S_final, Z_final, max ||S||
    over the second half).
    """
    k1, k2, k3, k4 = gains.as_tuple()
    S = np.array(S0, dtype=float)
    Z = np.array(Z0, dtype=float)
    h = dt
    a_, b_, c_ = 1.0 + h * k2 + h * h * k4, h * k1, h * h * k3
    nsteps = int(round(t_final / dt))
    mx = 0.0
    for n in range(nsteps):
        xi = disturbance((n + 1) * h, S, Z)
        w = S + h * (Z + xi)
        nw = float(np.linalg.norm(w))
        if nw > c_:
            e = nw - c_
            q = 2.0 * e / (b_ + math.sqrt(b_ * b_ + 4.0 * a_ * e))
            u = w / nw
            S = q * q * u
            Z = Z - h * (k3 * u + k4 * S)
        else:
            S = np.zeros(3)
            Z = Z - w / h
        if 2 * (n + 1) >= nsteps:
            mx = max(mx, float(np.linalg.norm(S)))
    return S, Z, mx


__all__ = ["simulate", "SimulationResult", "lyapunov_V", "scale_to_level", "naive_step_loop",
           "warmup", "DEFAULT_DT", "STAT_NAMES", "HAVE_NUMBA", "resolve_backend"]
