"""The cross-check's shared state and time horizon (used by every stage of ``crosscheck``).

* :class:`_Settings`: tolerances and integration settings, and the violation test;
* :class:`_Batch`: the main simulated batch and what the later stages need of it;
* :class:`_Findings`: confirmed violations, unconfirmed notes, worst values;
* :func:`_horizon` / :func:`_transient`: when a run's steady window may open (Z moves at about
  k3, S reaches its boundary layer in about 2 ||S0||^(1/2)/k1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gainsynth.gains import Gains
from gainsynth.simulation.claims import CertifiedBounds
from gainsynth.simulation.kinds import SQUARE, SQUARE_DUTY, SQUARE_PERIOD
from gainsynth.simulation.pointwise import format_vector
from gainsynth.simulation.sliding import SimulationResult


@dataclass
class _Settings:
    """Tolerances and integration settings shared by the stages."""

    dt: float
    rtol: float
    atol: float
    confirm: bool
    max_confirm: int
    backend: str

    def exceeds(self, value, bound):
        """The violation test ``value > bound (1 + rtol) + atol`` (elementwise)."""
        return value > bound * (1 + self.rtol) + self.atol


@dataclass
class _Batch:
    """The main simulated batch (stage 2) and what the later stages need of it."""

    res: SimulationResult
    labels: list[str]
    disturbances: list
    n_states: int
    t_steady: float
    t_final: float
    adversaries: list = field(default_factory=list)

    def state_txt(self, i: int) -> str:
        return f"S0={format_vector(self.res.S0[i])}, Z0={format_vector(self.res.Z0[i])}"


@dataclass
class _Findings:
    """Accumulated outcome: confirmed violations, unconfirmed notes, worst values."""

    violations: list[str] = field(default_factory=list)
    unconfirmed: list[str] = field(default_factory=list)
    worst: dict = field(default_factory=dict)
    worst_runs: dict = field(default_factory=dict)


#: Longest transient a confirmation run waits for (the non-quick cap of ``_horizon``).
TRANSIENT_CAP = 120.0


def _transient(gains: Gains, bounds: CertifiedBounds, S0: np.ndarray, Z0: np.ndarray, cap: float) -> float:
    """Transient estimate from these states (see :func:`_horizon`), at most ``cap``."""
    k1, _, k3, _ = gains.as_tuple()
    zmax = float(np.max(np.linalg.norm(Z0, axis=-1))) if len(Z0) else 0.0
    smax = float(np.max(np.linalg.norm(S0, axis=-1))) if len(S0) else 0.0
    return min(cap, 1.5 * (zmax + 2 * bounds.L) / k3 + 2 * math.sqrt(smax) / k1)


def _horizon(gains: Gains, bounds: CertifiedBounds, S0: np.ndarray, Z0: np.ndarray,
             disturbances: list, quick: bool) -> tuple[float, float]:
    """(t_steady, t_final): transient estimate + a window covering slow periodic members.

    The Z channel moves at speed about k3 (plus k4 ||S||), so reaching -xi from Z0 takes about
    (||Z0|| + L)/k3; the S channel reaches its boundary layer in about 2 ||S0||^(1/2)/k1.
    """
    t_tr = _transient(gains, bounds, S0, Z0, cap=math.inf)
    periods = [float(d.params[SQUARE_PERIOD]) for d in disturbances
               if d.kind == SQUARE and d.params[SQUARE_DUTY] < 1]
    window = max([4.0] + [min(2 * p, 20.0) for p in periods])
    window = min(window, 12.0) if quick else window
    t_tr = min(t_tr, 12.0 if quick else 120.0)
    return t_tr, t_tr + window
