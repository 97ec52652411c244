"""NumPy batch integrator of (44): the reference backend (``backend="numpy"``).

Vectorised over runs, one step at a time.  It evaluates the same shared formulas as the
compiled kernel (:func:`gainsynth.closed_loop.rhs3`, :func:`gainsynth.simulation.kinds.xi_of_kind`,
:func:`gainsynth.simulation.steps.implicit_step_batch`,
:func:`gainsynth.simulation.lyapunov.V_from_components`)
but with its own time loop and statistics bookkeeping, and without the kernel's phasor
recurrence, so agreement of the two backends checks the compiled loop.
"""
from __future__ import annotations

import math

import numpy as np

from gainsynth.closed_loop import rhs3
from gainsynth.simulation import statistics as sc
from gainsynth.simulation.kinds import INNER, NPARAM, RATE_INNER_KIND, RATE_LIMIT, RATE_LIMITED, xi_of_kind
from gainsynth.simulation.kinds import rate_limited_step as _rate_step
from gainsynth.simulation.lyapunov import V_from_components
from gainsynth.simulation.steps import implicit_step_batch

__all__ = ["batch_numpy"]


def _xi_groups(kinds, params):
    """[(kind, run indices, parameter offset)] for every (kind, rate-limited?) group present."""
    ratelim = kinds == RATE_LIMITED
    inner = np.where(ratelim, params[:, RATE_INNER_KIND].astype(np.int64), kinds)
    return [(int(kd), np.flatnonzero((inner == kd) & (ratelim == rl)), INNER if rl else 0)
            for kd in np.unique(inner) for rl in (False, True)
            if np.any((inner == kd) & (ratelim == rl))]


def _xi(params, t, S, Z, groups):
    xi = np.zeros_like(S)
    with np.errstate(over="ignore"):
        for kind, idx, off in groups:
            pT = params[idx].T
            x = xi_of_kind(kind, pT, off, t, S[idx, 0], S[idx, 1], S[idx, 2], Z[idx, 0], Z[idx, 1], Z[idx, 2])
            for j in range(3):
                xi[idx, j] = x[j]
    return xi


def _f(k, S, Z, xi):
    d = rhs3(*k, S[:, 0], S[:, 1], S[:, 2], Z[:, 0], Z[:, 1], Z[:, 2], xi[:, 0], xi[:, 1], xi[:, 2])
    return np.stack(d[:3], axis=-1), np.stack(d[3:], axis=-1)


def _V(Pv, S, Z):
    r = np.linalg.norm(S, axis=-1)
    return V_from_components(Pv, r, S[:, 0], S[:, 1], S[:, 2], Z[:, 0], Z[:, 1], Z[:, 2])


def batch_numpy(method, k, S0, Z0, kinds, params, dt, nsteps, i_steady, Pv, has_P, level, gamma,
                beta, use_env, stats, Sf, Zf, rec_every, recS, recZ, recV) -> None:
    """Advance every run over ``nsteps`` steps (same contract as ``_kernels.batch_numba``).

    Parameters
    ----------
    method : int
        0 implicit, 1 RK4.
    k : ndarray, shape (4,)
        Gains.
    S0, Z0 : ndarray, shape (N, 3)
    kinds : ndarray of int, shape (N,)
    params : ndarray, shape (N, NPARAM)
    dt : float
    nsteps, i_steady : int
        Number of steps; first step index of the steady window.
    Pv : ndarray, shape (6,)
        Entries of P (:func:`gainsynth.simulation.lyapunov.p_to_vec`), used if ``has_P``.
    has_P : bool
    level, gamma, beta : float
        Level set and envelope rates (``use_env``: track the envelope).
    use_env : bool
    stats : ndarray, shape (N, NSTAT)
        Output statistics.
    Sf, Zf : ndarray, shape (N, 3)
        Output final states.
    rec_every : int
        Record every ``rec_every`` steps into ``recS``, ``recZ`` (N, K, 3) and ``recV`` (N, K).
    """
    assert params.shape[1] == NPARAM
    k1, k2, k3, k4 = k
    N = S0.shape[0]
    S, Z = S0.copy(), Z0.copy()
    ratelim = kinds == RATE_LIMITED
    groups = _xi_groups(kinds, params)
    x = _xi(params, 0.0, S, Z, groups)
    px = x.copy()
    ld = params[:, RATE_LIMIT]
    h = dt
    inv_h = 1.0 / h
    a_, b_, c_ = 1.0 + h * k2 + h * h * k4, h * k1, h * h * k3
    st = stats
    st[:] = 0.0
    st[:, sc.V0] = np.nan
    st[:, sc.T_ENTER] = -1.0
    for col in (sc.MAX_ENV_EXCESS, sc.MAX_V_INSIDE, sc.MAX_S_INSIDE, sc.MAX_Z_INSIDE):
        st[:, col] = -np.inf
    for col in (sc.T_ENV_EXCESS, sc.V_ENV_EXCESS, sc.ENV_AT_EXCESS, sc.T_MAX_V_INSIDE,
                sc.T_MAX_S_INSIDE, sc.T_MAX_Z_INSIDE):
        st[:, col] = np.nan
    st[:, sc.NAN_STEP] = -1.0
    inside = np.zeros(N, bool)
    ratio = beta / gamma if gamma > 0 else 0.0
    decay = math.exp(-gamma * h) if gamma > 0 else 1.0
    rS = np.linalg.norm(S, axis=-1)
    rZ = np.linalg.norm(Z, axis=-1)
    eterm = np.zeros(N)
    if has_P:
        V0 = _V(Pv, S, Z)
        st[:, sc.V0] = V0
        inside = V0 <= level
        _enter(st, inside, 0.0, V0, level, rS, rZ)
        eterm = V0 - ratio
    maxS, maxZ = rS.copy(), rZ.copy()
    last_moving = np.where(rS > 0, 0, -1)
    ssum = np.zeros(N)
    nsum = 0
    alive = np.ones(N, bool)
    irec = 0

    def upd(col, tcol, val, t, mask):
        m = (val > st[:, col]) & mask
        st[m, col] = val[m]
        if tcol is not None:
            st[m, tcol] = t

    def xi_at(tt, SS, ZZ):
        if np.all(ratelim):
            return x
        return np.where(ratelim[:, None], x, _xi(params, tt, SS, ZZ, groups))

    for n in range(nsteps):
        t, t1 = n * h, (n + 1) * h
        if np.any(ratelim):
            g = _xi(params, t1, S, Z, groups)
            with np.errstate(invalid="ignore"):   # runs that are not rate limited have ld = 0
                xr = np.stack(_rate_step(x[:, 0], x[:, 1], x[:, 2], g[:, 0], g[:, 1], g[:, 2], h * ld), axis=-1)
            x = np.where(ratelim[:, None], xr, x)
        if method == 0:
            x = xi_at(t1, S, Z)
            new = implicit_step_batch(a_, b_, c_, h, inv_h, k3, k4, S[:, 0], S[:, 1], S[:, 2],
                                Z[:, 0], Z[:, 1], Z[:, 2], x[:, 0], x[:, 1], x[:, 2])
            S = np.stack(new[:3], axis=-1)
            Z = np.stack(new[3:], axis=-1)
        else:
            xa = xi_at(t, S, Z)
            aS, aZ = _f(k, S, Z, xa)
            xb = xi_at(t + h / 2, S + h / 2 * aS, Z + h / 2 * aZ)
            bS, bZ = _f(k, S + h / 2 * aS, Z + h / 2 * aZ, xb)
            xc = xi_at(t + h / 2, S + h / 2 * bS, Z + h / 2 * bZ)
            cS, cZ = _f(k, S + h / 2 * bS, Z + h / 2 * bZ, xc)
            xe = xi_at(t1, S + h * cS, Z + h * cZ)
            eS, eZ = _f(k, S + h * cS, Z + h * cZ, xe)
            S = S + h / 6 * (aS + 2 * bS + 2 * cS + eS)
            Z = Z + h / 6 * (aZ + 2 * bZ + 2 * cZ + eZ)
            x = xe
        upd(sc.MAX_XI, None, np.linalg.norm(x, axis=-1), t1, alive)
        upd(sc.MAX_XI_RATE, None, np.linalg.norm(x - px, axis=-1) / h, t1, alive)
        px = x.copy()
        rS = np.linalg.norm(S, axis=-1)
        rZ = np.linalg.norm(Z, axis=-1)
        bad = alive & ~(np.isfinite(rS) & np.isfinite(rZ))
        if np.any(bad):
            st[bad, sc.NAN_STEP] = n + 1
            last_moving[bad] = nsteps
            alive &= ~bad
            S[bad] = 0.0
            Z[bad] = 0.0
        last_moving = np.where(alive & (rS > 0), n + 1, last_moving)
        maxS = np.where(alive, np.maximum(maxS, rS), maxS)
        maxZ = np.where(alive, np.maximum(maxZ, rZ), maxZ)
        if n + 1 >= i_steady:
            upd(sc.MAX_S_STEADY, sc.T_MAX_S_STEADY, rS, t1, alive)
            upd(sc.MAX_Z_STEADY, sc.T_MAX_Z_STEADY, rZ, t1, alive)
            ssum += np.where(alive, rS, 0.0)
            nsum += 1
        V = np.zeros(N)
        if has_P:
            V = _V(Pv, S, Z)
            ins = inside & alive
            upd(sc.MAX_V_INSIDE, sc.T_MAX_V_INSIDE, V / level - 1.0, t1, ins)
            upd(sc.MAX_S_INSIDE, sc.T_MAX_S_INSIDE, rS, t1, ins)
            upd(sc.MAX_Z_INSIDE, sc.T_MAX_Z_INSIDE, rZ, t1, ins)
            out = ~inside & alive
            eterm = np.where(out, eterm * decay, eterm)
            if use_env:
                env = ratio + eterm
                ex = V / env - 1.0
                m = out & (ex > st[:, sc.MAX_ENV_EXCESS])
                st[m, sc.MAX_ENV_EXCESS] = ex[m]
                st[m, sc.T_ENV_EXCESS] = t1
                st[m, sc.V_ENV_EXCESS] = V[m]
                st[m, sc.ENV_AT_EXCESS] = env[m]
            enter = out & (V <= level)
            if np.any(enter):
                inside = inside | enter
                _enter(st, enter, t1, V, level, rS, rZ)
        if rec_every > 0 and (n + 1) % rec_every == 0 and irec < recS.shape[1]:
            recS[:, irec], recZ[:, irec], recV[:, irec] = S, Z, V
            irec += 1
    st[:, sc.MAX_S] = maxS
    st[:, sc.MAX_Z] = maxZ
    st[:, sc.MEAN_S_STEADY] = ssum / nsum if nsum else np.nan
    st[:, sc.T_S_ZERO] = np.where(last_moving >= nsteps, np.inf, (last_moving + 1) * h)
    Sf[:], Zf[:] = S, Z


def _enter(st, mask, t, V, level, rS, rZ) -> None:
    """Runs in ``mask`` enter {V <= level} at t: start their inside statistics."""
    st[mask, sc.T_ENTER] = t
    st[mask, sc.MAX_V_INSIDE] = V[mask] / level - 1.0
    st[mask, sc.T_MAX_V_INSIDE] = t
    st[mask, sc.MAX_S_INSIDE] = rS[mask]
    st[mask, sc.MAX_Z_INSIDE] = rZ[mask]
    st[mask, sc.T_MAX_S_INSIDE] = t
    st[mask, sc.T_MAX_Z_INSIDE] = t
