"""Adversarial simulation cross-check of a certificate for the closed loop (44).

A certificate hands over a :class:`CertifiedBounds`; :func:`cross_check` tries to break it:

1. **Pointwise adversary** (only with ``P``): at thousands of sampled states on the boundary
   {V = 1} and outside it, the disturbance xi = L grad_S V/||grad_S V|| maximises dV/dt
   exactly (xi enters only the S equation).  If max dV/dt > 0 somewhere on the boundary, that
   admissible disturbance leaves the ellipsoid from there (invariance is false); if
   dV/dt + gamma V > beta somewhere outside, the Lemma 1 envelope fails for the run starting
   there (both sides agree at t = 0 and the run's slope is larger).  The worst sampled points
   are also used as initial states for step 2.
2. **Simulated runs**: a batch of disturbances (:func:`gainsynth.simulation.disturbances.library`,
   plus tuned adversaries when ``quick=False``) x initial states (on {V = 1} and outside it when
   ``P`` is given, otherwise a spread of states), integrated by
   :func:`gainsynth.simulation.sliding.simulate`.  Checked along every run: V(t) <= envelope
   while outside, V(t) <= 1 after the first entry, ||S|| <= S_norm and ||Z|| <= Z_norm once
   inside the ellipsoid (or in the steady window t >= t_steady without ``P``).

Tolerances
----------
A simulated value ``v`` violates a bound ``B`` when ``v > B (1 + rtol) + atol``.  The default
``rtol = 5e-3`` is 1.4x the largest integration error of the steady maxima measured at the
default step dt = 5e-4 (``docs/simulation.md``: <= 3.6e-3 relative for square waves, whose
discontinuities and neutral Z offset make them the worst case; <= 2e-4 for the smooth and
rate-limited ones; references at dt = 2e-5).  Every
candidate violation is then *confirmed* by re-running that run with dt/4: it is reported only
if it also exceeds the bound there, with both values in the message.  The pointwise check
uses ``rtol_pointwise = 1e-9`` relative to the size of the terms of dV/dt (rounding only).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gainsynth.closed_loop import rhs
from gainsynth.errors import BadInputError, CrossCheckViolation
from gainsynth.gains import Gains, nonnegative, positive
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation.adversary import search_adversary
from gainsynth.simulation.kinds import SQUARE, SQUARE_DUTY, SQUARE_PERIOD
from gainsynth.simulation.sliding import DEFAULT_DT, lyapunov_V, scale_to_level, simulate, validate_P


@dataclass
class CertifiedBounds:
    """What a certificate claims (every field but ``L`` optional).

    Attributes
    ----------
    L : float
        ||xi|| <= L, the disturbance class the certificate assumes.
    S_norm, Z_norm : float, optional
        Certified bounds on ||S|| and ||Z|| once inside the ellipsoid (with ``P``) or in steady
        state (without).
    P : ndarray, shape (3, 3), optional
        V = zeta^T (P ⊗ I3) zeta; {V <= 1} is claimed invariant and attracting.
    gamma, beta : float, optional
        Lemma 1 envelope V(t) <= e^{-gamma t} V0 + beta/gamma (1 - e^{-gamma t}), claimed while
        outside {V <= 1}; ``beta`` defaults to ``gamma`` (the ellipsoid case gamma = beta = alpha2).
    L_dot : float, optional
        ||xi_dot|| <= L_dot is also assumed: then only disturbances respecting it are used.
    S_ultimate : float, optional
        An *ultimate* bound on ||S|| inside the ellipsoid (e.g. the cascade bound): the set
        {V <= 1, ||S|| <= S_ultimate} is claimed invariant (and attracting).  Needs ``P``; then
        ``S_norm`` is the bound over the whole ellipsoid.  Checked by a second batch started
        inside that set; the worst steady ||S|| is compared with it.
    finite_time : bool
        Claim that S reaches 0 (exactly, up to the integrator's sliding resolution) for every
        admissible disturbance; requires ``L_dot``.
    """

    L: float
    S_norm: float | None = None
    Z_norm: float | None = None
    P: np.ndarray | None = None
    gamma: float | None = None
    beta: float | None = None
    L_dot: float | None = None
    finite_time: bool = False
    S_ultimate: float | None = None

    def __post_init__(self) -> None:
        self.L = positive("L", self.L)
        if self.S_ultimate is not None:
            self.S_ultimate = positive("S_ultimate", self.S_ultimate)
            if self.P is None:
                raise BadInputError("S_ultimate is a bound inside the ellipsoid: it needs P")
        if self.S_norm is not None:
            self.S_norm = nonnegative("S_norm", self.S_norm)
        if self.Z_norm is not None:
            self.Z_norm = nonnegative("Z_norm", self.Z_norm)
        if self.L_dot is not None:
            self.L_dot = positive("L_dot", self.L_dot)
        if self.P is not None:
            self.P = validate_P(self.P)
        if self.gamma is not None:
            self.gamma = positive("gamma", self.gamma)
            self.beta = self.gamma if self.beta is None else positive("beta", self.beta)
            if self.P is None:
                raise BadInputError("gamma/beta describe V(t): they need P")
        elif self.beta is not None:
            raise BadInputError("beta given without gamma")
        if self.finite_time and self.L_dot is None:
            raise BadInputError("finite_time needs L_dot (no finite-time claim holds for merely bounded xi)")

    def to_json(self) -> dict:
        return {"L": self.L, "S_norm": self.S_norm, "Z_norm": self.Z_norm,
                "P": None if self.P is None else np.asarray(self.P).tolist(),
                "gamma": self.gamma, "beta": self.beta, "L_dot": self.L_dot,
                "finite_time": self.finite_time, "S_ultimate": self.S_ultimate}


@dataclass
class CrossCheckResult:
    """Outcome of :func:`cross_check`.

    Attributes
    ----------
    runs : int
        Simulated runs (disturbance x initial state), confirmation runs excluded.
    worst : dict
        Worst simulated value of each checked quantity: ``S_norm``, ``Z_norm`` (max ||S||,
        ||Z|| where the bound applies) and, with ``P``, ``V_inside`` (max V after entry) and
        ``env_excess`` (max V/envelope - 1 before entry).
    ratio : dict
        certified / simulated for ``S_norm`` and ``Z_norm`` (``None`` when no bound or the
        simulated value is 0); >= 1 is consistent, close to 1 is tight.
    violations : list of str
        One message per confirmed violation (run, initial state, time, value vs bound).
    S_converges : bool
        Whether ||S|| reaches 0 (<= ``S_floor``) for the smooth probe disturbances.
    S_residual : float
        Their largest ||S|| in the steady window.
    """

    runs: int
    worst: dict
    ratio: dict
    violations: list[str]
    S_converges: bool
    S_residual: float
    S_floor: float = 0.0
    worst_runs: dict = field(default_factory=dict)
    pointwise: dict = field(default_factory=dict)
    adversaries: list = field(default_factory=list)
    unconfirmed: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.violations

    def to_json(self) -> dict:
        def clean(v: Any):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, np.generic):
                return clean(v.item())
            return v
        return clean({
            "runs": self.runs, "worst": self.worst, "ratio": self.ratio,
            "violations": list(self.violations), "S_converges": self.S_converges,
            "S_residual": self.S_residual, "S_floor": self.S_floor, "worst_runs": self.worst_runs,
            "pointwise": self.pointwise, "adversaries": self.adversaries,
            "unconfirmed": list(self.unconfirmed), "settings": self.settings,
            "wall_time": self.wall_time, "ok": self.ok,
        })


def raise_on_violation(result: CrossCheckResult) -> CrossCheckResult:
    """Raise :class:`CrossCheckViolation` listing the violations, else return ``result``."""
    if result.violations:
        head = f"{len(result.violations)} cross-check violation(s): "
        raise CrossCheckViolation(head + "; ".join(result.violations[:5])
                                  + (" ..." if len(result.violations) > 5 else ""))
    return result


# --------------------------------------------------------------------------------------
# pointwise adversary
# --------------------------------------------------------------------------------------
def worst_case_vdot(gains: Gains, P, L: float, S, Z) -> tuple[np.ndarray, np.ndarray]:
    """max over ||xi|| <= L of dV/dt at states (S, Z) with S != 0, and the size of its terms.

    dV/dt = grad_S V·f_S(S, Z, 0) + grad_Z V·f_Z(S, Z) + grad_S V·xi, maximised by
    xi = L grad_S V/||grad_S V||.  Returns ``(vdot, scale)`` where ``scale`` is the sum of the
    absolute values of the three terms (for relative tolerances).
    """
    p11, p12, p13, p22, p23, p33 = dist.p_to_vec(P)
    S = np.asarray(S, dtype=float)
    Z = np.asarray(Z, dtype=float)
    r = np.linalg.norm(S, axis=-1, keepdims=True)
    if np.any(r == 0):
        raise BadInputError("worst_case_vdot needs S != 0 (V is not differentiable at S = 0)")
    q = np.sqrt(r)
    u = S / r
    a = np.sum(u * Z, axis=-1, keepdims=True)
    gS = (p11 + 3 * p12 * q + 2 * p22 * r - p13 * a / q) * u + (2 * p13 / q + 2 * p23) * Z
    gZ = (2 * p13 * q + 2 * p23 * r) * u + 2 * p33 * Z
    fS, fZ = rhs(S, Z, np.zeros_like(S), gains)
    t1 = np.sum(gS * fS, axis=-1)
    t2 = np.sum(gZ * fZ, axis=-1)
    t3 = L * np.linalg.norm(gS, axis=-1)
    return t1 + t2 + t3, np.abs(t1) + np.abs(t2) + t3


def _reduced_directions(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """About ``n`` directions covering the reduced state (r, a, b) over many decades of r.

    By rotation equivariance every state is equivalent to S = r e1, Z = a e1 + b e2 (b >= 0),
    and along a ray only the direction matters: a 2-D family (log r, angle of Z to S).  A
    tensor grid (angles clustered at 0 and pi, where trajectories align S with +-Z) plus as
    many random points.
    """
    n_grid = max(n // 2, 16)
    n_r = max(int(math.sqrt(2 * n_grid)), 4)
    n_th = max(n_grid // n_r, 4)
    lr = np.linspace(-10.0, 2.0, n_r)
    s = np.linspace(0.0, 1.0, n_th)
    th = 0.5 * math.pi * (1.0 - np.cos(math.pi * s))
    LR, TH = np.meshgrid(lr, th, indexing="ij")
    lr = np.concatenate([LR.ravel(), rng.uniform(-10.0, 2.0, n - LR.size if n > LR.size else 0)])
    th = np.concatenate([TH.ravel(), rng.uniform(0.0, math.pi, lr.size - TH.size)])
    rd = 10.0 ** lr
    S = np.zeros((rd.size, 3))
    S[:, 0] = rd
    Z = np.zeros((rd.size, 3))
    Z[:, 0] = np.cos(th)
    Z[:, 1] = np.sin(th)
    return S, Z


def pointwise_check(gains: Gains, bounds: CertifiedBounds, *, n: int = 4000, seed: int = 0,
                    outside_levels=(1.5, 4.0, 25.0), rtol: float = 1e-9) -> dict:
    """Sampled pointwise test of invariance (dV/dt <= 0 on V = 1) and of (56) outside.

    Returns a JSON-ready dict with the worst normalised margins, the worst states and the
    messages of any violation (``"violations"``).
    """
    if bounds.P is None:
        return {}
    rng = np.random.default_rng(seed)
    P = bounds.P
    Sd, Zd = _reduced_directions(n, rng)
    t = scale_to_level(P, Sd, Zd, 1.0)
    S, Z = t[:, None] * Sd, t[:, None] * Zd
    vdot, scale = worst_case_vdot(gains, P, bounds.L, S, Z)
    margin = vdot / scale
    i = int(np.argmax(margin))
    out: dict = {"n": n, "boundary_max_rel_vdot": float(margin[i]),
                 "boundary_worst_state": {"S": S[i].tolist(), "Z": Z[i].tolist(), "vdot": float(vdot[i])},
                 "violations": []}
    order = np.argsort(-margin)
    out["_boundary_worst"] = (S[order[:8]], Z[order[:8]])
    if margin[i] > rtol:
        out["violations"].append(
            f"invariance: at S={_v(S[i])}, Z={_v(Z[i])} on V=1 the admissible disturbance "
            f"xi = L grad_S V/||grad_S V|| gives dV/dt = {vdot[i]:.4g} > 0 "
            f"({margin[i]:.2e} of the term size; tol {rtol:g}); the run leaves the ellipsoid")
    if bounds.gamma is not None:
        g, b = bounds.gamma, bounds.beta
        worst = -np.inf
        for lev in outside_levels:
            t = scale_to_level(P, Sd, Zd, lev)
            S, Z = t[:, None] * Sd, t[:, None] * Zd
            vdot, scale = worst_case_vdot(gains, P, bounds.L, S, Z)
            V = lyapunov_V(P, S, Z)
            lhs = vdot + g * V - b
            m = lhs / (scale + g * V + b)
            j = int(np.argmax(m))
            if m[j] > worst:
                worst = float(m[j])
                out["outside_max_rel"] = worst
                out["outside_worst_state"] = {"S": S[j].tolist(), "Z": Z[j].tolist(), "V": float(V[j]),
                                              "vdot": float(vdot[j])}
            if m[j] > rtol:
                out["violations"].append(
                    f"envelope: at S={_v(S[j])}, Z={_v(Z[j])} (V={V[j]:.4g}) the worst admissible xi "
                    f"gives dV/dt + gamma V - beta = {lhs[j]:.4g} > 0, so V(t) exceeds "
                    f"e^(-gamma t) V0 + beta/gamma (1 - e^(-gamma t)) right after t=0")
    return out


def _v(x) -> str:
    return "[" + ", ".join(f"{c:.4g}" for c in np.asarray(x).ravel()) + "]"


# --------------------------------------------------------------------------------------
# initial states
# --------------------------------------------------------------------------------------
def initial_states(gains: Gains, bounds: CertifiedBounds, *, quick: bool = True, seed: int = 0,
                   extra: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Initial states for the batch: on {V = 1} and outside (levels 4, 25) when P is given.

    Directions: S, Z aligned / opposed / orthogonal, pure S, pure Z, random ones, and
    ``extra`` (e.g. the worst boundary points of the pointwise check).  Without P a spread of
    states with ||S|| up to 1 and ||Z|| up to 3 L.  Returns (S0, Z0, tags).
    """
    rng = np.random.default_rng(seed + 7)
    e1, e2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    dg = np.ones(3) / math.sqrt(3.0)
    if bounds.P is not None:
        dirs = [(1e-2 * e1, -e1), (1e-2 * e1, e2), (np.zeros(3), dg), (dg, np.zeros(3))]
        if not quick:
            dirs += [(1e-2 * e1, e1), (1e-4 * dg, -dg), (1e-6 * e1, e2), (1.0 * e1, -e1),
                     (1e-3 * dg, e1 - e2)]
            for _ in range(8):
                dirs.append((10 ** rng.uniform(-5, 0) * rng.normal(size=3), rng.normal(size=3)))
        Sd = np.array([d[0] for d in dirs])
        Zd = np.array([d[1] for d in dirs])
        tags = [f"dir{i}" for i in range(len(dirs))]
        if extra is not None:
            Sd = np.vstack([Sd, extra[0]])
            Zd = np.vstack([Zd, extra[1]])
            tags += [f"pointwise-worst{i}" for i in range(len(extra[0]))]
        levels = (1.0, 4.0) if quick else (1.0, 1.5, 4.0, 25.0)
        S0, Z0, T = [], [], []
        for lev in levels:
            t = scale_to_level(bounds.P, Sd, Zd, lev)
            S0.append(t[:, None] * Sd)
            Z0.append(t[:, None] * Zd)
            T += [f"{tg}@V0={lev:g}" for tg in tags]
        return np.vstack(S0), np.vstack(Z0), T
    L = bounds.L
    states = [(np.zeros(3), np.zeros(3)), (0.5 * e1, np.zeros(3)), (np.zeros(3), 2 * L * e2),
              (0.1 * dg, -2 * L * dg), (1e-3 * e1, L * e1)]
    if not quick:
        for _ in range(10):
            states.append((10 ** rng.uniform(-4, 0) * rng.normal(size=3), L * rng.normal(size=3)))
    S0 = np.array([s for s, _ in states])
    Z0 = np.array([z for _, z in states])
    return S0, Z0, [f"state{i}" for i in range(len(states))]


# --------------------------------------------------------------------------------------
# the cross-check
# --------------------------------------------------------------------------------------
def ultimate_states(bounds: CertifiedBounds, *, quick: bool = True, seed: int = 0):
    """States inside {V <= 1, ||S|| <= S_ultimate}: S = 0 or ||S|| = S_ultimate, Z on V = 1."""
    rng = np.random.default_rng(seed + 11)
    e = np.eye(3)
    dg = np.ones(3) / math.sqrt(3.0)
    zdirs = [e[0], -e[0], e[1], dg]
    if not quick:
        zdirs += list(rng.normal(size=(6, 3)))
    S0, Z0, tags = [], [], []
    for i, zd in enumerate(zdirs):
        zd = np.asarray(zd) / np.linalg.norm(zd)
        for j, sd in enumerate((np.zeros(3), bounds.S_ultimate * zd, -bounds.S_ultimate * zd,
                                bounds.S_ultimate * np.cross(zd, e[2] if abs(zd[2]) < 0.9 else e[0]))):
            if np.linalg.norm(sd) > 0:
                sd = sd / np.linalg.norm(sd) * bounds.S_ultimate
            # largest Z along zd with V(sd, t zd) <= 1 (V increases with t beyond the minimum)
            lo, hi = 0.0, 1.0
            while lyapunov_V(bounds.P, sd[None], (hi * zd)[None])[0] < 1.0:
                hi *= 2.0
            if lyapunov_V(bounds.P, sd[None], np.zeros((1, 3)))[0] > 1.0:
                continue
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if lyapunov_V(bounds.P, sd[None], (mid * zd)[None])[0] <= 1.0:
                    lo = mid
                else:
                    hi = mid
            S0.append(sd)
            Z0.append(lo * zd * (1 - 1e-9))
            tags.append(f"ult{i}.{j}")
    return np.array(S0), np.array(Z0), tags


def _horizon(gains: Gains, bounds: CertifiedBounds, S0: np.ndarray, Z0: np.ndarray,
             disturbances: list, quick: bool) -> tuple[float, float]:
    """(t_steady, t_final): transient estimate + a window covering slow periodic members.

    The Z channel moves at speed about k3 (plus k4 ||S||), so reaching -xi from Z0 takes about
    (||Z0|| + L)/k3; the S channel reaches its boundary layer in about 2 ||S0||^(1/2)/k1.
    """
    k1, _, k3, _ = gains.as_tuple()
    zmax = float(np.max(np.linalg.norm(Z0, axis=-1))) if len(Z0) else 0.0
    smax = float(np.max(np.linalg.norm(S0, axis=-1))) if len(S0) else 0.0
    t_tr = 1.5 * (zmax + 2 * bounds.L) / k3 + 2 * math.sqrt(smax) / k1
    periods = [float(d.params[SQUARE_PERIOD]) for d in disturbances
               if d.kind == SQUARE and d.params[SQUARE_DUTY] < 1]
    window = max([4.0] + [min(2 * p, 20.0) for p in periods])
    window = min(window, 12.0) if quick else window
    t_tr = min(t_tr, 12.0 if quick else 120.0)
    return t_tr, t_tr + window


def _residual_probe(gains: Gains, bounds: CertifiedBounds, dt: float, t_steady: float,
                    t_final: float, backend: str) -> tuple[bool, float, float, list]:
    """Smooth disturbances (the paper's sinusoid scaled to L, a rotating one), from rest.

    With L_dot given the frequency is L_dot/L (the fastest admissible).  Returns
    (converges, residual, floor, names).  ``floor = h^2 k3`` is the discrete sliding resolution
    of the implicit step (S is exactly 0 while sliding).
    """
    L = bounds.L
    w = 3.5 if bounds.L_dot is None else bounds.L_dot / L
    probes = [dist.paper_sinusoid(L, w), dist.rotating(L, w)]
    res = simulate(gains, probes, np.zeros((1, 3)), np.zeros((1, 3)), t_final=t_final, dt=dt,
                   t_steady=t_steady, backend=backend)
    residual = float(np.max(res["max_S_steady"]))
    floor = dt * dt * gains.k3
    return residual <= floor, residual, floor, [p.name for p in probes]


def cross_check(gains: Gains, bounds: CertifiedBounds, *, quick: bool = True, seed: int = 0,
                dt: float | None = None, rtol: float = 5e-3, atol: float = 1e-12,
                confirm: bool = True, max_confirm: int = 12, search_budget: int | None = None,
                backend: str = "auto") -> CrossCheckResult:
    """Try to falsify ``bounds`` by simulation of (44) with adversarial disturbances.

    Parameters
    ----------
    gains : Gains
    bounds : CertifiedBounds
    quick : bool
        ``True``: ~15 disturbances x ~12-28 initial states, no search (well under a second for
        the paper's gains).  ``False``: ~100 disturbances, more states, and derivative-free
        adversary searches (:func:`gainsynth.simulation.adversary.search_adversary`).
    seed : int
        Seed of every random choice (states, random disturbances, searches).
    dt : float, optional
        Step; defaults to :data:`gainsynth.simulation.sliding.DEFAULT_DT`.
    rtol, atol : float
        Violation when value > bound (1 + rtol) + atol (see the module docstring).
    confirm : bool
        Re-run candidate violations with dt/4 and keep only those that persist.
    max_confirm : int
        At most this many candidates per check are re-run; others are listed in
        ``unconfirmed``.
    search_budget : int, optional
        Simulated runs per adversary search (``quick=False`` only; default 400).
    backend : str
        Simulation backend.

    Returns
    -------
    CrossCheckResult
    """
    t_start = time.perf_counter()
    if not isinstance(bounds, CertifiedBounds):
        raise BadInputError("bounds must be a CertifiedBounds")
    dt = DEFAULT_DT if dt is None else positive("dt", dt)
    rtol = nonnegative("rtol", rtol)
    atol = nonnegative("atol", atol)
    violations: list[str] = []
    unconfirmed: list[str] = []

    # 1. pointwise adversary ------------------------------------------------------------------
    pw = pointwise_check(gains, bounds, n=2000 if quick else 20000, seed=seed)
    extra = pw.pop("_boundary_worst", None)
    if extra is not None and quick:
        extra = (extra[0][:2], extra[1][:2])
    violations += pw.get("violations", [])

    # 2. batch ---------------------------------------------------------------------------------
    S0, Z0, tags = initial_states(gains, bounds, quick=quick, seed=seed, extra=extra)
    disturbances = dist.library(bounds.L, L_dot=bounds.L_dot, P=bounds.P, quick=quick, seed=seed)
    t_steady, t_final = _horizon(gains, bounds, S0, Z0, disturbances, quick)
    adversaries = []
    if not quick:
        budget = 400 if search_budget is None else int(search_budget)
        objectives = ["S_norm", "Z_norm"] + (["V"] if bounds.P is not None else [])
        for obj in objectives:
            for family in ("square", "mixed"):
                found = search_adversary(gains, bounds.L, objective=obj, family=family,
                                         L_dot=bounds.L_dot, P=bounds.P, budget=budget,
                                         seed=seed, dt=max(dt, 1e-3), backend=backend)
                adversaries.append(found.to_json())
                disturbances.append(found.best)
    res = simulate(gains, disturbances, S0, Z0, t_final=t_final, dt=dt, t_steady=t_steady,
                   P=bounds.P, gamma=bounds.gamma, beta=bounds.beta, backend=backend)
    st = res.stats
    labels = [f"{res.disturbances[d].name} from {tags[s]}" for d, s in zip(res.dist_index, res.state_index)]

    def state_txt(i):
        return f"S0={_v(res.S0[i])}, Z0={_v(res.Z0[i])}"

    # NaN / disturbance-bound sanity (a failure here is a simulator bug, also reported)
    for i in np.flatnonzero(st["nan_step"] >= 0):
        violations.append(f"numerics: run {labels[i]} became non-finite at step {int(st['nan_step'][i])}")
    for i in np.flatnonzero(st["max_xi"] > bounds.L * (1 + 1e-12)):
        violations.append(f"disturbance: run {labels[i]} used ||xi|| = {st['max_xi'][i]:.6g} > L = {bounds.L:.6g}")

    has_P = bounds.P is not None
    inside_any = st["t_enter"] >= 0
    checks = []  # (key, values, times, bound, description)
    if has_P:
        sv = np.where(inside_any, st["max_S_inside"], -np.inf)
        zv = np.where(inside_any, st["max_Z_inside"], -np.inf)
        st_t, zt_t = st["t_max_S_inside"], st["t_max_Z_inside"]
        where = "after entering V<=1"
    else:
        sv, zv = st["max_S_steady"], st["max_Z_steady"]
        st_t, zt_t = st["t_max_S_steady"], st["t_max_Z_steady"]
        where = f"for t >= {t_steady:.3g} s"
    if bounds.S_norm is not None:
        checks.append(("S_norm", sv, st_t, bounds.S_norm, f"||S|| {where}"))
    if bounds.Z_norm is not None:
        checks.append(("Z_norm", zv, zt_t, bounds.Z_norm, f"||Z|| {where}"))
    worst = {"S_norm": float(np.max(sv)) if np.any(np.isfinite(sv)) else None,
             "Z_norm": float(np.max(zv)) if np.any(np.isfinite(zv)) else None}
    worst_runs = {}
    for key, vals in (("S_norm", sv), ("Z_norm", zv)):
        if np.any(np.isfinite(vals)):
            i = int(np.argmax(vals))
            worst_runs[key] = labels[i]

    # violation candidates: list of (check name, run index, value, time, bound, text)
    cands: dict[str, list] = {}
    for key, vals, times, bound, what in checks:
        bad = np.flatnonzero(vals > bound * (1 + rtol) + atol)
        cands[key] = [(i, float(vals[i]), float(times[i]), bound, what) for i in bad]
    if has_P:
        vin = np.where(inside_any, st["max_V_inside"], -np.inf)
        worst["V_inside"] = float(np.max(vin) + 1.0) if np.any(np.isfinite(vin)) else None
        bad = np.flatnonzero(vin > rtol + atol)
        cands["invariance"] = [(i, float(vin[i] + 1.0), float(st["t_max_V_inside"][i]), 1.0,
                                "V after entering V<=1") for i in bad]
        never = np.flatnonzero(~inside_any)
        if bounds.gamma is not None:
            ex = st["max_env_excess"]
            worst["env_excess"] = float(np.max(ex[np.isfinite(ex)])) if np.any(np.isfinite(ex)) else None
            bad = np.flatnonzero(ex > rtol + atol)
            cands["envelope"] = [(i, float(st["V_env_excess"][i]), float(st["t_env_excess"][i]),
                                  float(st["env_at_excess"][i]), "V vs Lemma 1 envelope") for i in bad]
        else:
            # attractivity without a rate: a run that never enters is suspicious only if its
            # final V is not decreasing towards 1; report it as unconfirmed information.
            for i in never[:max_confirm]:
                unconfirmed.append(f"attractivity: run {labels[i]} ({state_txt(i)}) had not entered V<=1 by "
                                   f"t={res.t_final:.3g} s (no rate certified, not a violation)")

    # 3. confirmation at dt/4 ---------------------------------------------------------------
    for key, items in cands.items():
        if not items:
            continue
        items.sort(key=lambda it: -(it[1] / max(it[3], 1e-300)))
        head, rest = items[:max_confirm], items[max_confirm:]
        fine = None
        if confirm:
            idx = np.array([it[0] for it in head])
            fine = simulate(gains, [res.disturbances[res.dist_index[i]] for i in idx], res.S0[idx], res.Z0[idx],
                            t_final=t_final, dt=dt / 4, t_steady=t_steady, pairing="zip", P=bounds.P,
                            gamma=bounds.gamma, beta=bounds.beta, backend=backend)
        for j, (i, val, tt, bound, what) in enumerate(head):
            msg = (f"{key}: run {labels[i]} ({state_txt(i)}): {what} reached {val:.6g} at t={tt:.4g} s "
                   f"> certified {bound:.6g} (rtol {rtol:g}, dt={dt:g})")
            if fine is None:
                violations.append(msg)
                continue
            fst = fine.stats
            if key == "S_norm":
                fv = fst["max_S_inside"][j] if has_P else fst["max_S_steady"][j]
                fb = bound
            elif key == "Z_norm":
                fv = fst["max_Z_inside"][j] if has_P else fst["max_Z_steady"][j]
                fb = bound
            elif key == "invariance":
                fv = fst["max_V_inside"][j] + 1.0 if fst["t_enter"][j] >= 0 else -np.inf
                fb = 1.0
            else:  # envelope
                fv = fst["max_env_excess"][j] + 1.0
                fb = 1.0
                val = val / bound
                msg = (f"{key}: run {labels[i]} ({state_txt(i)}): V = {st['V_env_excess'][i]:.6g} at "
                       f"t={tt:.4g} s > envelope {bound:.6g} (V0={st['V0'][i]:.4g}, rtol {rtol:g}, dt={dt:g})")
            if fv > fb * (1 + rtol) + atol:
                violations.append(msg + f"; confirmed at dt={dt / 4:g}: {fv:.6g}" +
                                  (" (ratio to envelope)" if key == "envelope" else ""))
            else:
                unconfirmed.append(msg + f"; NOT confirmed at dt={dt / 4:g}: {fv:.6g} (integration error)")
        for (i, val, tt, bound, what) in rest:
            unconfirmed.append(f"{key}: run {labels[i]}: {what} {val:.6g} > {bound:.6g} (not re-run)")
        if rest and any(v.startswith(key + ":") for v in violations):
            violations.append(f"{key}: {len(rest)} further run(s) exceeded the bound (not re-run)")

    # 3b. ultimate S bound: start inside {V <= 1, ||S|| <= S_ultimate}; it must stay ------------
    if bounds.S_ultimate is not None:
        uS0, uZ0, utags = ultimate_states(bounds, quick=quick, seed=seed)
        ures = simulate(gains, disturbances, uS0, uZ0, t_final=t_final, dt=dt, t_steady=t_steady,
                        P=bounds.P, backend=backend)
        ust = ures.stats
        ulabels = [f"{ures.disturbances[d].name} from {utags[k]}" for d, k in zip(ures.dist_index, ures.state_index)]
        umax = ust["max_S_inside"]
        steady_S = float(np.max(st["max_S_steady"])) if len(st["max_S_steady"]) else 0.0
        worst["S_direct_inside"] = worst.get("S_norm")
        # tightness compares steady values (runs started at ||S|| = S_ultimate would make the
        # initial value the "worst"); invariance below uses the max over all times
        u_steady = ust["max_S_steady"]
        worst["S_norm"] = max(float(np.max(u_steady)), steady_S)
        worst_runs["S_norm"] = (ulabels[int(np.argmax(u_steady))] if np.max(u_steady) >= steady_S
                                else labels[int(np.argmax(st["max_S_steady"]))])
        bad = np.flatnonzero(umax > bounds.S_ultimate * (1 + rtol) + atol)
        if len(bad):
            idx = bad[:max_confirm]
            fine = simulate(gains, [ures.disturbances[ures.dist_index[i]] for i in idx], ures.S0[idx],
                            ures.Z0[idx], t_final=t_final, dt=dt / 4, t_steady=t_steady, pairing="zip",
                            P=bounds.P, backend=backend) if confirm else None
            for j, i in enumerate(idx):
                msg = (f"S_ultimate: run {ulabels[i]} (S0={_v(ures.S0[i])}, Z0={_v(ures.Z0[i])}): ||S|| "
                       f"left {{V<=1, ||S|| <= {bounds.S_ultimate:.6g}}}: reached {umax[i]:.6g} at "
                       f"t={ust['t_max_S_inside'][i]:.4g} s (rtol {rtol:g}, dt={dt:g})")
                fv = None if fine is None else float(fine.stats["max_S_inside"][j])
                if fv is None or fv > bounds.S_ultimate * (1 + rtol) + atol:
                    violations.append(msg + ("" if fv is None else f"; confirmed at dt={dt / 4:g}: {fv:.6g}"))
                else:
                    unconfirmed.append(msg + f"; NOT confirmed at dt={dt / 4:g}: {fv:.6g} (integration error)")
        late = np.flatnonzero(st["max_S_steady"] > bounds.S_ultimate * (1 + rtol) + atol)
        for i in late[:max_confirm]:
            unconfirmed.append(f"S_ultimate: run {labels[i]} ({state_txt(i)}) still has ||S|| = "
                               f"{st['max_S_steady'][i]:.3g} > {bounds.S_ultimate:.3g} for t >= {t_steady:.3g} s "
                               f"(slow attraction, not a violation of invariance)")

    # 4. residual: does S converge to 0? ----------------------------------------------------
    conv, resid, floor, probe_names = _residual_probe(gains, bounds, dt, t_steady, t_final, backend)
    if bounds.finite_time:
        ftr = np.where(res.stats["max_S_steady"] > floor)[0]
        if not conv:
            violations.append(f"finite_time: smooth probe ({', '.join(probe_names)}) keeps ||S|| up to "
                              f"{resid:.3g} > {floor:.3g} for t >= {t_steady:.3g} s")
        for i in ftr[:max_confirm]:
            violations.append(f"finite_time: run {labels[i]} ({state_txt(i)}) keeps ||S|| = "
                              f"{st['max_S_steady'][i]:.3g} for t >= {t_steady:.3g} s")

    # tightness is about steady values: the max of ||Z|| inside the ellipsoid is reached at
    # its boundary at t = 0 by construction, so report that separately
    if has_P and len(st["max_Z_steady"]):
        worst["Z_inside"] = worst.get("Z_norm")
        worst["Z_norm"] = float(np.max(st["max_Z_steady"]))
        worst_runs["Z_norm"] = labels[int(np.argmax(st["max_Z_steady"]))]
    ratio = {}
    s_claim = bounds.S_ultimate if bounds.S_ultimate is not None else bounds.S_norm
    for key, bound in (("S_norm", s_claim), ("Z_norm", bounds.Z_norm)):
        w = worst.get(key)
        ratio[key] = (bound / w) if (bound is not None and w is not None and w > 0) else None
    settings = {"quick": quick, "seed": seed, "dt": dt, "rtol": rtol, "atol": atol,
                "t_steady": t_steady, "t_final": res.t_final, "n_disturbances": len(disturbances),
                "n_states": len(S0), "method": res.method, "backend": res.backend,
                "state_steps": res.state_steps, "sim_wall_time": res.wall_time,
                "residual_probes": probe_names}
    return CrossCheckResult(runs=res.n_runs, worst=worst, ratio=ratio, violations=violations,
                            S_converges=conv, S_residual=resid, S_floor=floor, worst_runs=worst_runs,
                            pointwise={k: v for k, v in pw.items() if k != "violations"},
                            adversaries=adversaries, unconfirmed=unconfirmed, settings=settings,
                            wall_time=time.perf_counter() - t_start)


__all__ = ["CertifiedBounds", "CrossCheckResult", "cross_check", "raise_on_violation",
           "pointwise_check", "worst_case_vdot", "initial_states"]
