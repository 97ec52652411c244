"""Adversarial cross-check of a finite-time certificate (:class:`FiniteTimeClaim`).

A finite-time certificate claims, for every disturbance with ||xi|| <= L and
||xi_dot|| <= L_dot, that S reaches 0 and stays there from ``T(x0)`` on.  Its evidence
carries ``P`` and ``eps`` (the decay V' <= -eps ||S||^(-1/2) ||zeta||^2 of
V = zeta^T (P ⊗ I3) zeta, zeta = [S/||S||^(1/2); S; Z + xi]) and the bound
``T_bound_per_unit_zeta0`` (``T_bound`` for a requested initial state).
:func:`cross_check_finite_time` attacks every one of these claims:

1. **Bound arithmetic**: from the decay, d/dt V^(1/2) <= -eps/(2 lambda_max(P)^(1/2)) and
   V0 <= lambda_max ||zeta0||^2, so T <= 2 lambda_max ||zeta0||/eps; a claimed per-unit bound
   below 2 lambda_max/eps is not implied by (P, eps).
2. **Pointwise adversary**: the decay inequality at sampled states under the worst admissible
   xi_dot (:func:`gainsynth.simulation.pointwise.pointwise_check_finite_time`).
3. **Simulated runs**: every member of the rate-limited disturbance library
   (:func:`gainsynth.simulation.disturbances.library` with ``L_dot``, all members respect both
   bounds) from the claim's initial states and a spread of others; the implicit integrator
   slides exactly, so ``t_S_zero`` (the time after which S is exactly 0) is the simulated
   settling time, compared with ``T(x0)``.
4. **Confirmation**: each candidate violation is re-run at dt/4 and reported only if it
   persists; a run that has not settled by a horizon shorter than its bound is undecided
   (``unconfirmed``), never a violation.

A settling time violates ``T`` when ``t_S_zero > T (1 + rtol) + 2 dt`` (the settling time is
measured on the grid, and the implicit step is first order).
"""
from __future__ import annotations

import time

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.gains import Gains, nonnegative, positive
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation.claims import CertifiedBounds, CrossCheckResult, FiniteTimeClaim
from gainsynth.simulation.pointwise import format_vector, pointwise_check_finite_time
from gainsynth.simulation.sliding import DEFAULT_DT, simulate
from gainsynth.simulation.states import initial_states

__all__ = ["cross_check_finite_time", "finite_time_states", "settle_tolerance"]


def settle_tolerance(T, dt: float, rtol: float):
    """The largest settling time consistent with a bound ``T``: ``T (1 + rtol) + 2 dt``."""
    return T * (1 + rtol) + 2 * dt


def finite_time_states(gains: Gains, claim: FiniteTimeClaim, *, quick: bool = True,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Initial states: the claim's ``x0`` (with its ``T_bound``) and a spread of others.

    Parameters
    ----------
    gains : Gains
    claim : FiniteTimeClaim
    quick : bool
        5 spread states, else 15.
    seed : int

    Returns
    -------
    S0, Z0 : ndarray, shape (m, 3)
    tags : list of str
    """
    S0, Z0, tags = initial_states(gains, CertifiedBounds(claim.L), quick=quick, seed=seed)
    if claim.x0 is not None:
        S0 = np.vstack([claim.x0[:, :3], S0])
        Z0 = np.vstack([claim.x0[:, 3:], Z0])
        tags = [f"x0#{i}" for i in range(claim.x0.shape[0])] + tags
    return S0, Z0, tags


def cross_check_finite_time(gains: Gains, claim: FiniteTimeClaim, *, quick: bool = True, seed: int = 0,
                            dt: float | None = None, rtol: float = 5e-3, confirm: bool = True,
                            max_confirm: int = 12, max_horizon: float | None = None,
                            n_pointwise: int | None = None, backend: str = "auto") -> CrossCheckResult:
    """Try to falsify a finite-time certificate: S reaches 0 by ``T(x0)`` and stays.

    Parameters
    ----------
    gains : Gains
    claim : FiniteTimeClaim
        E.g. ``FiniteTimeClaim.from_evidence(result.evidence, L=d.L, L_dot=d.L_dot, x0=x0)``.
    quick : bool
        Quick library and 5 spread states (plus ``claim.x0``), 4000 pointwise states; else
        the thorough library, 15 spread states, 40000 pointwise states.
    seed : int
        Seed of every random choice.
    dt : float, optional
        Step (default :data:`gainsynth.simulation.sliding.DEFAULT_DT`).
    rtol : float
        Relative tolerance on the settling time (module docstring).
    confirm : bool
        Re-run candidate violations at dt/4 and keep those that persist.
    max_confirm : int
        At most this many candidates are re-run (the others are counted).
    max_horizon : float, optional
        Longest simulated horizon (default 60 s quick, 300 s thorough); the horizon is
        1.25 x the largest bound among the simulated states, capped by this.
    n_pointwise : int, optional
        Number of pointwise states (default above).
    backend : str
        Simulation backend.

    Returns
    -------
    CrossCheckResult
        ``violations`` lists confirmed failures, with prefixes ``finite_time T bound:``
        (arithmetic), ``finite_time decay:`` (pointwise), ``finite_time settle:`` (simulated);
        ``worst["t_settle"]`` is the largest simulated settling time and
        ``worst["settle_over_T"]`` the largest ratio to its bound; ``ratio["T_bound"]`` is
        bound / settling time of the tightest run; ``S_converges`` says whether every run
        settled within the horizon.

    Raises
    ------
    BadInputError
        ``claim`` is not a :class:`FiniteTimeClaim`, or bad ``dt``/``rtol``/``max_horizon``.
    """
    t_start = time.perf_counter()
    if not isinstance(claim, FiniteTimeClaim):
        raise BadInputError("claim must be a FiniteTimeClaim")
    dt = DEFAULT_DT if dt is None else positive("dt", dt)
    rtol = nonnegative("rtol", rtol)
    horizon_cap = (60.0 if quick else 300.0) if max_horizon is None else positive("max_horizon", max_horizon)
    violations: list[str] = []
    unconfirmed: list[str] = []

    # 1. the bound follows from (P, eps)?
    lmax = float(np.max(np.linalg.eigvalsh(claim.P)))
    implied = 2.0 * lmax / claim.eps
    if claim.T_bound_per_unit_zeta0 < implied * (1 - 1e-12):
        violations.append(f"finite_time T bound: T_bound_per_unit_zeta0 = {claim.T_bound_per_unit_zeta0:.6g} < "
                          f"2 lambda_max(P)/eps = {implied:.6g}, the bound the decay with this P and eps implies")

    # 2. pointwise decay
    pw = pointwise_check_finite_time(gains, claim, n=n_pointwise or (4000 if quick else 40000), seed=seed)
    violations += pw.pop("violations")

    # 3. simulated settling times
    S0, Z0, tags = finite_time_states(gains, claim, quick=quick, seed=seed)
    T = claim.T_at(S0, Z0)
    if claim.T_bound is not None:
        T[:claim.T_bound.size] = claim.T_bound
    t_final = float(min(1.25 * np.max(T), horizon_cap))
    disturbances = dist.library(claim.L, L_dot=claim.L_dot, quick=quick, seed=seed)
    res = simulate(gains, disturbances, S0, Z0, t_final=t_final, dt=dt, t_steady=0.5 * t_final,
                   backend=backend)
    st = res.stats
    Tr = T[res.state_index]
    settle = st["t_S_zero"]
    labels = [f"{res.disturbances[d].name} from {tags[s]}"
              for d, s in zip(res.dist_index, res.state_index, strict=True)]
    for i in np.flatnonzero(st["nan_step"] >= 0):
        violations.append(f"numerics: run {labels[i]} became non-finite at step {int(st['nan_step'][i])}")
    for i in np.flatnonzero(st["max_xi_rate"] > claim.L_dot * (1 + 1e-9)):
        violations.append(f"disturbance: run {labels[i]} used ||xi_dot|| = {st['max_xi_rate'][i]:.6g} > "
                          f"L_dot = {claim.L_dot:.6g}")
    late = settle > settle_tolerance(Tr, dt, rtol)
    decidable = res.t_final >= settle_tolerance(Tr, dt, rtol)
    for i in np.flatnonzero(late & ~decidable)[:max_confirm]:
        unconfirmed.append(f"finite_time settle: run {labels[i]} had not settled by the horizon "
                           f"{res.t_final:.4g} s < its bound {Tr[i]:.4g} s (undecided)")
    cands = np.flatnonzero(late & decidable)
    cands = cands[np.argsort(-(np.minimum(settle[cands], 1e300) / Tr[cands]))]
    head, rest = cands[:max_confirm], cands[max_confirm:]
    fine = None
    if confirm and len(head):
        fine = simulate(gains, [res.disturbances[res.dist_index[i]] for i in head], res.S0[head], res.Z0[head],
                        t_final=res.t_final, dt=dt / 4, pairing="zip", backend=backend)
    for j, i in enumerate(head):
        when = ("had not settled by the horizon" if not np.isfinite(settle[i])
                else f"settled only at t={settle[i]:.4g} s")
        msg = (f"finite_time settle: run {labels[i]} (S0={format_vector(res.S0[i])}, Z0={format_vector(res.Z0[i])}) "
               f"{when} ({res.t_final:.4g} s simulated) > certified T = {Tr[i]:.6g} s (rtol {rtol:g}, dt={dt:g})")
        if fine is None:
            violations.append(msg)
            continue
        fs = float(fine.stats["t_S_zero"][j])
        if fs > settle_tolerance(Tr[i], dt / 4, rtol):
            violations.append(msg + f"; confirmed at dt={dt / 4:g}: settles at {fs:.6g} s")
        else:
            unconfirmed.append(msg + f"; NOT confirmed at dt={dt / 4:g}: settles at {fs:.6g} s (integration error)")
    if len(rest) and any(v.startswith("finite_time settle:") for v in violations):
        violations.append(f"finite_time settle: {len(rest)} further run(s) exceeded their bound (not re-run)")

    finite = np.isfinite(settle)
    worst = {"t_settle": float(np.max(settle)) if len(settle) else None,
             "settle_over_T": float(np.max(settle / Tr)) if len(settle) else None}
    worst_runs = {"settle_over_T": labels[int(np.argmax(settle / Tr))]} if len(settle) else {}
    tight = settle > 0
    ratio = {"T_bound": float(np.min(Tr[tight] / settle[tight])) if np.any(tight) else None}
    settings = {"quick": quick, "seed": seed, "dt": dt, "rtol": rtol, "t_final": res.t_final,
                "n_disturbances": len(disturbances), "n_states": len(S0), "method": res.method,
                "backend": res.backend, "state_steps": res.state_steps, "sim_wall_time": res.wall_time,
                "T_bound_implied_per_unit_zeta0": implied}
    return CrossCheckResult(runs=res.n_runs, worst=worst, ratio=ratio, violations=violations,
                            S_converges=bool(np.all(finite)),
                            S_residual=float(np.max(np.linalg.norm(res.S_final, axis=-1))),
                            S_floor=0.0, worst_runs=worst_runs, pointwise=pw, unconfirmed=unconfirmed,
                            settings=settings, wall_time=time.perf_counter() - t_start)
