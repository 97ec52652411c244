"""Pointwise adversaries: the worst admissible disturbance at sampled states, in closed form.

No simulation: at a state the disturbance (or its rate) enters dV/dt linearly, so the worst
admissible one is known exactly (along the gradient of V) and a certificate's pointwise
inequality can be tested at many states at once.
"""
from __future__ import annotations

import math

import numpy as np

from gainsynth.closed_loop import rhs
from gainsynth.errors import BadInputError
from gainsynth.gains import Gains
from gainsynth.simulation.claims import CertifiedBounds, FiniteTimeClaim
from gainsynth.simulation.lyapunov import grad_S_V_times_sqrt_r, grad_Z_V, lyapunov_V, p_to_vec, scale_to_level

__all__ = ["worst_case_vdot", "worst_case_vdot_finite_time", "pointwise_check",
           "pointwise_check_finite_time", "reduced_directions", "format_vector"]


def _gradients(P, S: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(grad_S V, grad_Z V) at states with S != 0 (formulas of :mod:`gainsynth.simulation.lyapunov`)."""
    Pv = p_to_vec(P)
    r = np.linalg.norm(S, axis=-1, keepdims=True)
    if np.any(r == 0):
        raise BadInputError("the pointwise check needs S != 0 (V is not differentiable at S = 0)")
    comps = (S[..., 0], S[..., 1], S[..., 2], Z[..., 0], Z[..., 1], Z[..., 2])
    gS = np.stack(grad_S_V_times_sqrt_r(Pv, *comps), axis=-1) / np.sqrt(r)
    gZ = np.stack(grad_Z_V(Pv, *comps), axis=-1)
    return gS, gZ


def worst_case_vdot(gains: Gains, P, L: float, S, Z) -> tuple[np.ndarray, np.ndarray]:
    """max over ||xi|| <= L of dV/dt at states (S, Z) with S != 0, and the size of its terms.

    dV/dt = grad_S V·f_S(S, Z, 0) + grad_Z V·f_Z(S, Z) + grad_S V·xi, maximised by
    xi = L grad_S V/||grad_S V||.

    Parameters
    ----------
    gains : Gains
    P : array_like, shape (3, 3)
    L : float
    S, Z : array_like, shape (n, 3)
        States, S != 0.

    Returns
    -------
    vdot, scale : ndarray, shape (n,)
        The maximum, and the sum of the absolute values of its three terms (for relative
        tolerances).

    Raises
    ------
    BadInputError
        A state with S = 0.
    """
    S = np.asarray(S, dtype=float)
    Z = np.asarray(Z, dtype=float)
    gS, gZ = _gradients(P, S, Z)
    fS, fZ = rhs(S, Z, np.zeros_like(S), gains)
    t1 = np.sum(gS * fS, axis=-1)
    t2 = np.sum(gZ * fZ, axis=-1)
    t3 = L * np.linalg.norm(gS, axis=-1)
    return t1 + t2 + t3, np.abs(t1) + np.abs(t2) + t3


def worst_case_vdot_finite_time(gains: Gains, P, L_dot: float, S, W) -> tuple[np.ndarray, np.ndarray]:
    """max over ||xi_dot|| <= L_dot of dV/dt in the finite-time coordinates (S, W = Z + xi).

    S' = -k1 S/||S||^(1/2) - k2 S + W and W' = -k3 S/||S|| - k4 S + xi_dot, so
    dV/dt = grad_S V·f_S(S, W, 0) + grad_W V·f_Z(S, W) + grad_W V·xi_dot, maximised by
    xi_dot = L_dot grad_W V/||grad_W V||.

    Parameters
    ----------
    gains : Gains
    P : array_like, shape (3, 3)
    L_dot : float
    S, W : array_like, shape (n, 3)
        States, S != 0.

    Returns
    -------
    vdot, scale : ndarray, shape (n,)
        The maximum and the sum of the absolute values of its three terms.

    Raises
    ------
    BadInputError
        A state with S = 0.
    """
    S = np.asarray(S, dtype=float)
    W = np.asarray(W, dtype=float)
    gS, gW = _gradients(P, S, W)
    fS, fW = rhs(S, W, np.zeros_like(S), gains)
    t1 = np.sum(gS * fS, axis=-1)
    t2 = np.sum(gW * fW, axis=-1)
    t3 = L_dot * np.linalg.norm(gW, axis=-1)
    return t1 + t2 + t3, np.abs(t1) + np.abs(t2) + t3


def reduced_directions(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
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

    Parameters
    ----------
    gains : Gains
    bounds : CertifiedBounds
        Needs ``P`` (else ``{}`` is returned); ``gamma``/``beta`` add the envelope test.
    n : int
        Number of sampled directions.
    seed : int
    outside_levels : sequence of float
        Levels V0 > 1 where the envelope inequality is tested.
    rtol : float
        Tolerance relative to the size of the terms of dV/dt.

    Returns
    -------
    dict
        JSON-ready: the worst normalised margins, the worst states and the messages of any
        violation (``"violations"``); ``"_boundary_worst"`` holds the 8 worst boundary states
        (for the simulation stage, not JSON).
    """
    if bounds.P is None:
        return {}
    rng = np.random.default_rng(seed)
    P = bounds.P
    Sd, Zd = reduced_directions(n, rng)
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
            f"invariance: at S={format_vector(S[i])}, Z={format_vector(Z[i])} on V=1 the admissible disturbance "
            f"xi = L grad_S V/||grad_S V|| gives dV/dt = {vdot[i]:.4g} > 0 "
            f"({margin[i]:.2e} of the term size; tol {rtol:g}); the run leaves the ellipsoid")
    if bounds.gamma is not None and bounds.beta is not None:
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
                    f"envelope: at S={format_vector(S[j])}, Z={format_vector(Z[j])} (V={V[j]:.4g}) the worst "
                    f"admissible xi "
                    f"gives dV/dt + gamma V - beta = {lhs[j]:.4g} > 0, so V(t) exceeds "
                    f"e^(-gamma t) V0 + beta/gamma (1 - e^(-gamma t)) right after t=0")
    return out


def format_vector(x) -> str:
    """Compact ``[a, b, c]`` text of a vector (for messages)."""
    return "[" + ", ".join(f"{c:.4g}" for c in np.asarray(x).ravel()) + "]"


def pointwise_check_finite_time(gains: Gains, claim: FiniteTimeClaim, *, n: int = 4000, seed: int = 0,
                                rtol: float = 1e-9) -> dict:
    """Sampled test of the finite-time decay V' <= -eps ||S||^(-1/2) ||zeta||^2 under the worst xi_dot.

    States S = r e1, W = rho (cos th e1 + sin th e2) (every state up to a rotation, which
    leaves the claim invariant) with log10 r in [-10, 2], log10 rho in [-6, 2], th in [0, pi];
    the worst admissible xi_dot is :func:`worst_case_vdot_finite_time`'s.

    Parameters
    ----------
    gains : Gains
    claim : FiniteTimeClaim
    n : int
        Number of sampled states.
    seed : int
    rtol : float
        Tolerance relative to the size of the terms (rounding only).

    Returns
    -------
    dict
        JSON-ready: ``n``, ``max_rel_excess`` (worst (V' + eps r^(-1/2) ||zeta||^2)/size),
        ``worst_state`` and ``violations`` (messages).
    """
    rng = np.random.default_rng(seed)
    m = max(n, 16)
    lr = np.concatenate([np.linspace(-10.0, 2.0, m // 2), rng.uniform(-10.0, 2.0, m - m // 2)])
    lw = rng.uniform(-6.0, 2.0, m)
    th = rng.uniform(0.0, np.pi, m)
    S = np.zeros((m, 3))
    S[:, 0] = 10.0 ** lr
    W = np.stack([np.cos(th), np.sin(th), np.zeros(m)], axis=-1) * (10.0 ** lw)[:, None]
    vdot, scale = worst_case_vdot_finite_time(gains, claim.P, claim.L_dot, S, W)
    r = S[:, 0]
    decay = claim.eps * (r + r * r + np.sum(W * W, axis=-1)) / np.sqrt(r)
    excess = (vdot + decay) / (scale + decay)
    i = int(np.argmax(excess))
    out: dict = {"n": m, "max_rel_excess": float(excess[i]),
                 "worst_state": {"S": S[i].tolist(), "W": W[i].tolist(), "vdot": float(vdot[i]),
                                 "claimed_decay": float(decay[i])},
                 "violations": []}
    if excess[i] > rtol:
        out["violations"].append(
            f"finite_time decay: at S={format_vector(S[i])}, W=Z+xi={format_vector(W[i])} the admissible xi_dot = "
            f"L_dot grad_W V/||grad_W V|| gives dV/dt = {vdot[i]:.4g} > -eps ||S||^(-1/2) ||zeta||^2 = "
            f"{-decay[i]:.4g} ({excess[i]:.2e} of the term size; tol {rtol:g})")
    return out
