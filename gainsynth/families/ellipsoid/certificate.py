"""The verified ellipsoid certificate in physical units (what ``certify`` hands back).

Floats for use (V, bounds, Lemma 1 data, the cross-check's bounds); the exact rational data it
was verified from sit in ``exact``.  Each form builds its certificate (``EllipsoidForm.certificate``)
and says through the fields below what differs (which P bounds V from below, whether the decay holds
only after an outer phase, whether the simulator may attack P); nothing here asks which form it is.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gainsynth.lemma1 import ellipsoid_entry_time

__all__ = ["EllipsoidCertificate", "certificate_from_P_data"]


@dataclass
class EllipsoidCertificate:
    """A verified ellipsoid certificate in physical units (floats; exact data in ``exact``)."""

    P: np.ndarray
    alpha1: float
    alpha2: float
    S_norm: float
    Z_norm: float
    L: float
    S_bound_kind: str = "cascade"
    form: str = "3-state"
    S_direct: float = math.inf
    S_cascade: float = math.inf
    tau: tuple = ()
    N1: np.ndarray | None = None
    N2: np.ndarray | None = None
    gains: tuple = ()
    exact: dict = field(default_factory=dict, repr=False)
    #: gsta form: P of V = [phi(S); Z]' (P2 (x) I3) [phi(S); Z], phi(S) = (||S||^-1/2 + k2/k1) S.
    P2: np.ndarray | None = None
    #: The P whose eigenvalues bound V (P on the coordinates the form uses: (s, a) for the 2-state
    #: form, P2 for gsta); None means P itself.
    P_reduced: np.ndarray | None = None
    #: Forms whose decay holds only once an outer phase has brought the state into their region
    #: (gsta, region): why no Lemma 1 envelope or entry time from t = 0 is claimed.  None: global.
    outer_phase_note: str | None = None
    #: The simulator may attack P itself (False for gsta's rank-2 P: its bounds are attacked).
    attack_P: bool = True
    #: The decay V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) is certified where ||S|| <= this
    #: (physical; inf for the whole-space forms, the LMI region for gsta and region).
    decay_region_S: float = math.inf

    def _P_reduced(self) -> np.ndarray:
        return self.P if self.P_reduced is None else self.P_reduced

    @property
    def lam_min(self) -> float:
        """lam_min of the (reduced) P: V >= lam_min ||zeta||^2 >= lam_min ||S||."""
        return float(np.linalg.eigvalsh(self._P_reduced()).min())

    @property
    def lam_max(self) -> float:
        """lam_max of the (reduced) P."""
        return float(np.linalg.eigvalsh(self._P_reduced()).max())

    def V(self, S, Z) -> float:
        """V(S, Z) = zeta^T (P (x) I) zeta."""
        S, Z = np.asarray(S, float), np.asarray(Z, float)
        r = float(np.linalg.norm(S))
        z1 = S / math.sqrt(r) if r > 0 else np.zeros(3)
        zeta = [z1, S, Z]
        return float(sum(self.P[i, j] * zeta[i] @ zeta[j] for i in range(3) for j in range(3)))

    def bounds_for_crosscheck(self) -> dict:
        """Keyword arguments of ``simulation.crosscheck.CertifiedBounds`` for this certificate."""
        # S_norm is the better of the bound over the whole ellipsoid (direct) and the cascade
        # bound, which is ultimate (valid once ||S|| is below it): the simulator checks each
        # with its own meaning.
        # The 2-state form's P has a zero s^2 row/column; V stays positive definite in (S, Z).
        if not self.attack_P:
            # e.g. gsta: P has rank 2 (V is positive definite in (S, Z) through phi, but the simulator's
            # validate_P wants P > 0 or the 2-state pattern): the steady-window bounds are attacked.
            return {"L": self.L, "S_norm": self.S_norm, "Z_norm": self.Z_norm}
        out = {"L": self.L, "S_norm": self.S_direct, "Z_norm": self.Z_norm,
               "P": self.P.tolist(), "gamma": self.alpha2 if self.alpha2 > 0 else None,
               "beta": self.alpha2 if self.alpha2 > 0 else None}
        if self.S_cascade is not None and self.S_cascade < self.S_direct:
            out["S_ultimate"] = self.S_cascade
            # the energy cascade's invariant set holds the states of {V <= 1} with S = 0
            out["S_ultimate_from_rest"] = self.S_bound_kind == "energy-cascade"
        return out

    def entry_time(self, S0, Z0, level: float = 1.01) -> float:
        """Time after which V <= level (> 1) from (S0, Z0): see lemma1.ellipsoid_entry_time."""
        return ellipsoid_entry_time(self.V(S0, Z0), self.alpha1, self.alpha2, self.lam_min, level)

    def lemma1(self) -> dict:
        """Lemma 1 data.  With alpha2 > 0: V' + gamma V <= beta outside {V <= 1}, gamma = beta =
        alpha2.  With alpha2 = 0 (energy / 2-state forms) gamma = beta = 0: the exponential
        estimate (57)/(59) is not available; the r^(-1/2) weight gives a finite entry time."""
        if self.outer_phase_note is not None:
            return {"gamma": 0.0, "beta": 0.0, "available": False, "note": self.outer_phase_note}
        # the paper's Lemma 1 writes lam_min(P), lam_max(P) as alpha1, alpha2; the JSON does not, since
        # alpha1, alpha2 are the decay rates everywhere else in the evidence
        base: dict[str, Any] = {"gamma": self.alpha2, "beta": self.alpha2, "lam_min_P": self.lam_min,
                                "lam_max_P": self.lam_max, "available": self.alpha2 > 0}
        if self.alpha2 > 0:
            base["note"] = ("V' + gamma V <= beta holds outside {V <= 1}; envelope (59) "
                            "V(t) <= 1 + e^(-gamma t)(V(0) - 1) for V(0) >= 1, V <= 1 inside.")
        else:
            c = self.alpha1 * math.sqrt(self.lam_min)
            base["note"] = ("alpha2 = 0: gamma = beta = 0, Lemma 1's exponential estimate is not "
                            "available. Outside {V <= 1}: V' <= -alpha1 (lam_min/V)^(1/2) (V - 1), so V "
                            "falls from V0 to mu > 1 within T = (2/c)[(w0 - wm) + (1/2) ln((w0 - 1)(wm + 1)"
                            "/((w0 + 1)(wm - 1)))], w = sqrt(V), c = alpha1 sqrt(lam_min).")
            base["entry_rate_c"] = c
        return base

    def entry_time_closed_form(self, V0: float, level: float = 1.01) -> float:
        """alpha2 = 0 closed form of the entry time (equals ellipsoid_entry_time)."""
        if V0 <= level:
            return 0.0
        c = self.alpha1 * math.sqrt(self.lam_min)
        w0, wm = math.sqrt(V0), math.sqrt(level)
        return (2 / c) * ((w0 - wm) + 0.5 * math.log((w0 - 1) * (wm + 1) / ((w0 + 1) * (wm - 1))))


def certificate_from_P_data(lx: dict, b, ex: dict, form: str, **kw: Any) -> EllipsoidCertificate:
    """The float certificate of verified 3x3-P data ``lx`` (a whole-space certificate, or a region's
    last link) with bounds ``b`` (``ellipsoid.form.Bounds``); ``ex`` is kept as the exact data."""
    def f(M):
        return np.array([[float(v) for v in r] for r in M])
    return EllipsoidCertificate(P=f(lx["P"]), alpha1=float(lx["alpha1"]), alpha2=float(lx["alpha2"]),
                                S_norm=b.S, Z_norm=b.Z, L=float(lx["L"]), S_bound_kind=b.kind,
                                S_direct=b.S_direct, S_cascade=b.S_cascade,
                                tau=tuple(float(t) for t in lx["tau"]), N1=f(lx["N1"]), N2=f(lx["N2"]),
                                gains=tuple(float(x) for x in lx["k"]), exact=ex, form=form, **kw)
