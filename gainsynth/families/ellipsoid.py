"""The ``ellipsoid`` family: an attractive invariant ellipsoid for ||xi|| <= L.

V = zeta^T (P (x) I3) zeta with zeta = [S/||S||^(1/2); S; Z] and the certificate

    V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1)      for every ||xi|| <= L,

so {V <= 1} is invariant and attracts every trajectory.  Derivation, proofs and
the meaning of every block: ``docs/theory-sound.md``.

Pipeline of :meth:`EllipsoidFamily.certify`:

1. normalise the loop (S in units (L/k1)^2, Z in units L, time in L/k1^2),
   which leaves three gain parameters kappa2, kappa3, kappa4;
2. solve a cached, DPP-parametrised CVXPY problem (compiled once per process)
   that maximises the uniform LMI margin for given (alpha1, alpha2) and a given
   level on (P^-1)_33 (the squared Z bound); a short alpha scan picks alpha,
   a bisection on the level shrinks the ellipsoid;
3. round the solution to rationals, map it *exactly* to physical units and
   re-check every block in float (eigenvalues) and exactly (LDL^T over Q),
   plus the multiplier identity (exact) and P > 0.  Only a point that passes
   every check is reported ``certified``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.families.base import MethodResult, Verdict
from gainsynth.families.ellipsoid_core import (X_EXPS_ELLIPSOID, combine, ellipsoid_blocks,
                                              multiplier_basis, multiplier_residual, to_array)
from gainsynth.gains import Disturbance, Gains
from gainsynth.lemma1 import ellipsoid_entry_time
from gainsynth import verify as V

#: L is inflated by this factor before use (covers the rounding of a float L such as 0.35*sqrt(3)).
L_INFLATE = Fraction(1) + Fraction(1, 2**40)
#: Scale of s = ||S||^(1/2) in normalised units (the physical floor 2L/k1).
S0 = Fraction(2)
#: Smallest uniform SDP margin (normalised, scaled units) that is accepted as a candidate.
ACCEPT_MARGIN = 1e-9
#: Float check: margin relative to max(1, ||block||).
FLOAT_REL_MARGIN = 1e-10
#: Exact check: absolute margin on the scaled (normalised) blocks.
EXACT_MARGIN = Fraction(1, 10**11)
#: Denominator cap when rounding the solver's values.
MAX_DEN = 10**12
#: alpha1 / kappa3 ratios of the scan and alpha2 / (kappa2 kappa3) ratios.
ALPHA1_RATIOS = (0.5, 0.8, 1.2, 2.0)
ALPHA2_RATIOS = (0.0, 0.05, 0.2)


# ============================================================================ normalisation
@dataclass(frozen=True)
class Normalisation:
    """Exact rational change of units (see theory-sound.md, section 'Normalisation')."""

    k: tuple            # exact physical gains (Fractions)
    L: Fraction         # inflated rational L
    sh: Fraction        # sigma^(1/2) = L/k1: unit of s = ||S||^(1/2)
    kappa: tuple        # normalised gains (1, kappa2, kappa3, kappa4)
    d2: Fraction        # extra scale of the s^2 coordinate inside the SDP

    @classmethod
    def of(cls, gains: Gains, L: float) -> "Normalisation":
        k1, k2, k3, k4 = gains.as_fractions()
        Lq = Fraction(L) * L_INFLATE
        kap = (Fraction(1), k2 * Lq / k1**2, k3 / k1**2, k4 * Lq**2 / k1**4)
        return cls((k1, k2, k3, k4), Lq, Lq / k1, kap, _d2_class(float(kap[1])))

    def dz(self) -> tuple:
        """Solver scaling of zeta_r = (s, s^2, a) in normalised units."""
        return (S0, S0 * S0 * self.d2, Fraction(1))

    def x_scale(self) -> tuple:
        """Physical x = (1, s, s^2, a, b, s b) -> solver-scaled normalised units."""
        sh, Lq = self.sh, self.L
        dz = self.dz()
        return (Fraction(1), sh * dz[0], sh * sh * dz[1], Lq, Lq, sh * Lq * dz[0])


def _d2_class(kappa2: float) -> Fraction:
    """Extra scale of the s^2 coordinate: the LMI forces p22 ~ kappa2^2 p33 (theory-sound.md)."""
    if kappa2 >= 0.01:
        return Fraction(1)
    if kappa2 >= 0.001:
        return Fraction(10)
    return Fraction(100)


# ============================================================================ the cached SDP
class _EllipsoidSDP:
    """maximise lam  s.t. every block <= -lam I, Pt >= lam I, (Pt^-1)_ii <= level.

    Parameters: kappa2..4, alpha1, alpha2, level.  Compiled once (DPP)."""

    def __init__(self, which: int, d2: Fraction):
        import cvxpy as cp
        self.cp = cp
        basis = multiplier_basis(X_EXPS_ELLIPSOID)
        self.basis = basis
        dz = (float(S0), float(S0 * S0 * d2), 1.0)
        self.dz = dz
        Pt = cp.Variable((3, 3), symmetric=True, name="Pt")
        c = cp.Variable(len(basis), name="c")
        tau = cp.Variable(4, name="tau")
        lam = cp.Variable(name="lam")
        k2, k3, k4 = (cp.Parameter(nonneg=True, name=n) for n in ("kappa2", "kappa3", "kappa4"))
        a1, a2 = cp.Parameter(nonneg=True, name="alpha1"), cp.Parameter(nonneg=True, name="alpha2")
        level = cp.Parameter(pos=True, name="level")
        P = [[Pt[i, j] * (1.0 / (dz[i] * dz[j])) for j in range(3)] for i in range(3)]
        cl = [c[i] for i in range(len(basis))]
        N1, N2 = combine(basis, cl, 0), combine(basis, cl, 1)
        s0 = float(S0)
        D = (1.0, s0, dz[1], 1.0, 1.0, s0)
        blocks = ellipsoid_blocks((1.0, k2, k3, k4), 1.0, a1, a2, P, [tau[i] for i in range(4)],
                                  N1, N2, scale=D)
        cons = []
        for _, (M, _s) in blocks.items():
            E = _cvx(cp, M)
            n = len(M)
            cons.append(-(E + E.T) / 2 - lam * np.eye(n) >> 0)
        e = np.zeros((3, 1))
        e[which] = 1.0
        cons += [Pt >> lam * np.eye(3), tau >= 0, cp.abs(c) <= 1e4, cp.trace(Pt) <= 1e4, lam <= 1,
                 cp.bmat([[cp.reshape(level, (1, 1), order="C"), e.T], [e, Pt]]) >> 0]
        self.problem = cp.Problem(cp.Maximize(lam), cons)
        assert self.problem.is_dcp(dpp=True)
        self.vars = dict(Pt=Pt, c=c, tau=tau, lam=lam)
        self.params = dict(kappa2=k2, kappa3=k3, kappa4=k4, alpha1=a1, alpha2=a2, level=level)
        self.n_solves = 0
        self.solver_seconds = 0.0

    def run(self, kappa, alpha1, alpha2, level, solver="CLARABEL"):
        from gainsynth.solve import SolveStatus, solve
        p = self.params
        p["kappa2"].value, p["kappa3"].value, p["kappa4"].value = (float(x) for x in kappa[1:])
        p["alpha1"].value, p["alpha2"].value, p["level"].value = float(alpha1), float(alpha2), float(level)
        out = solve(self.problem, solver, tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
        self.n_solves += 1
        self.solver_seconds += out.solver_seconds or 0.0
        lam = None
        vals = None
        if out.status is SolveStatus.SOLVED and self.vars["lam"].value is not None:
            lam = float(self.vars["lam"].value)
            vals = {k: np.array(v.value, dtype=float) for k, v in self.vars.items()}
        return out, lam, vals


def _cvx(cp, M):
    return cp.bmat([[cp.reshape(e if isinstance(e, cp.Expression) else cp.Constant(float(e)),
                                (1, 1), order="C") for e in row] for row in M])


_CACHE: dict = {}


def _sdp(which: int, d2: Fraction) -> _EllipsoidSDP:
    key = (which, d2)
    if key not in _CACHE:
        _CACHE[key] = _EllipsoidSDP(which, d2)
    return _CACHE[key]


# ============================================================================ certificate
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
    S_direct: float = math.inf
    S_cascade: float = math.inf
    tau: tuple = ()
    N1: np.ndarray | None = None
    N2: np.ndarray | None = None
    gains: tuple = ()
    exact: dict = field(default_factory=dict, repr=False)

    @property
    def lam_min(self) -> float:
        return float(np.linalg.eigvalsh(self.P).min())

    @property
    def lam_max(self) -> float:
        return float(np.linalg.eigvalsh(self.P).max())

    def V(self, S, Z) -> float:
        """V(S, Z) = zeta^T (P (x) I) zeta."""
        S, Z = np.asarray(S, float), np.asarray(Z, float)
        r = float(np.linalg.norm(S))
        z1 = S / math.sqrt(r) if r > 0 else np.zeros(3)
        zeta = [z1, S, Z]
        return float(sum(self.P[i, j] * zeta[i] @ zeta[j] for i in range(3) for j in range(3)))

    def bounds_for_crosscheck(self) -> dict:
        # S_norm is the better of the bound over the whole ellipsoid (direct) and the cascade
        # bound, which is ultimate (valid once ||S|| is below it): the simulator checks each
        # with its own meaning.
        out = {"L": self.L, "S_norm": self.S_direct, "Z_norm": self.Z_norm,
               "P": self.P.tolist(), "gamma": self.alpha2 if self.alpha2 > 0 else None,
               "beta": self.alpha2 if self.alpha2 > 0 else None}
        if self.S_cascade is not None and self.S_cascade < self.S_direct:
            out["S_ultimate"] = self.S_cascade
        return out

    def entry_time(self, S0, Z0, level: float = 1.01) -> float:
        """Time after which V <= level (> 1) from (S0, Z0): see lemma1.ellipsoid_entry_time."""
        return ellipsoid_entry_time(self.V(S0, Z0), self.alpha1, self.alpha2, self.lam_min, level)

    def lemma1(self) -> dict:
        return {"gamma": self.alpha2, "beta": self.alpha2, "alpha1": self.lam_min,
                "alpha2": self.lam_max,
                "note": "V' + gamma V <= beta holds outside {V <= 1}; envelope (59) "
                        "V(t) <= 1 + e^(-gamma t)(V(0) - 1) for V(0) >= 1, V <= 1 inside."}


def physical_from_normalised(nz: Normalisation, Pt, c, tau, a1, a2) -> dict:
    """Exact map of a rational normalised solution to physical units (theory-sound.md)."""
    k1 = nz.k[0]
    Lq, sh = nz.L, nz.sh
    dz = nz.dz()
    dzeta = (sh * dz[0], sh * sh * dz[1], Lq * dz[2])     # physical zeta_r = dzeta * scaled
    basis = multiplier_basis(X_EXPS_ELLIPSOID)
    N1t, N2t = combine(basis, list(c), 0), combine(basis, list(c), 1)
    xs = nz.x_scale()
    # normalised (unscaled) x~ = x / (sh-scaling); solver x^ = x~ / D.  Physical N = f D^-1 N~ D^-1
    dn = (Fraction(1), sh, sh * sh, Lq, Lq, sh * Lq)
    P = [[Pt[i][j] / (dzeta[i] * dzeta[j]) for j in range(3)] for i in range(3)]
    fw, fu = k1, k1 * k1 / Lq
    N1 = [[fw * N1t[i][j] / (dn[i] * dn[j]) for j in range(6)] for i in range(6)]
    N2 = [[fu * N2t[i][j] / (dn[i] * dn[j]) for j in range(6)] for i in range(6)]
    t1, t2, t3, t4 = tau
    taup = (fw * t1 / Lq**2, fu * t2 / Lq**2, fw * t3 / (sh * sh * Lq**2), fu * t4 / (sh * sh * Lq**2))
    return {"P": P, "N1": N1, "N2": N2, "tau": taup, "alpha1": a1 * k1, "alpha2": a2 * k1 * k1 / Lq,
            "x_scale": xs, "fw": fw, "fu": fu, "Pt": Pt}


def build_check_blocks(k, L2, alpha1, alpha2, P, tau, N1, N2, x_scale, fw, fu, P_scale) -> dict:
    """Every block the certificate promises, rebuilt from physical data (only + - * /).

    The radial blocks are congruence-scaled by ``x_scale`` and divided by fw / fu (positive),
    which brings them to the solver's units; P is checked as diag(P_scale) P diag(P_scale)."""
    bl = ellipsoid_blocks(k, L2, alpha1, alpha2, P, tau, N1, N2, scale=x_scale)
    out = {}
    for name, (M, s) in bl.items():
        f = fw if name in ("weighted", "perp_weighted") else fu
        out[name] = (to_array([[v / f for v in row] for row in M]), s)
    Ps = [[P[i][j] * P_scale[i] * P_scale[j] for j in range(3)] for i in range(3)]
    out["P"] = (to_array(Ps), ">=0")
    out["tau"] = (to_array([[t if i == j else 0 * t for j, t in enumerate(tau)] for i in range(4)]), ">=0")
    return out


def verify_exact_data(ex: dict) -> dict:
    """Float + exact re-check of exact (Fraction) certificate data.  Returns a report dict."""
    k = ex["k"]
    args = (k, ex["L"] ** 2, ex["alpha1"], ex["alpha2"], ex["P"], ex["tau"], ex["N1"], ex["N2"],
            ex["x_scale"], ex["fw"], ex["fu"], ex["P_scale"])
    blocks_q = build_check_blocks(*args)
    # float re-check: same builder on floats
    fl = lambda v: float(v)  # noqa: E731
    fargs = (tuple(map(fl, k)), fl(ex["L"] ** 2), fl(ex["alpha1"]), fl(ex["alpha2"]),
             [[fl(v) for v in r] for r in ex["P"]], tuple(map(fl, ex["tau"])),
             [[fl(v) for v in r] for r in ex["N1"]], [[fl(v) for v in r] for r in ex["N2"]],
             tuple(map(fl, ex["x_scale"])), fl(ex["fw"]), fl(ex["fu"]), tuple(map(fl, ex["P_scale"])))
    blocks_f = build_check_blocks(*fargs)
    tau_block = blocks_f.pop("tau")
    fc = V.float_check(blocks_f, FLOAT_REL_MARGIN)
    tau_q = blocks_q.pop("tau")
    xc = V.exact_check(blocks_q, EXACT_MARGIN)
    tc = V.exact_check({"tau": tau_q}, Fraction(0))
    res = multiplier_residual(ex["N1"], ex["N2"], X_EXPS_ELLIPSOID)
    ident = all(Fraction(v) == 0 for v in res.values())
    a_ok = ex["alpha1"] > 0 and ex["alpha2"] >= 0
    passed = fc.passed and xc.passed and tc.passed and ident and a_ok
    fails = fc.failures() + xc.failures + tc.failures
    if not ident:
        fails.append("multiplier identity r^-1/2 x'N1x + x'N2x == 0 does not hold exactly")
    if not a_ok:
        fails.append("alpha1 > 0 and alpha2 >= 0 required")
    return {"passed": passed, "float": fc, "exact": xc, "identity": ident, "failures": fails,
            "float_margin": FLOAT_REL_MARGIN, "exact_margin": EXACT_MARGIN,
            "min_float_slack": min(-b.extreme_eig if b.sense == "<=0" else b.extreme_eig
                                   for b in fc.blocks)}


def _bounds(ex: dict, k, Lq: Fraction) -> dict:
    """Bounds read off the exact P: ||Z|| <= sqrt((P^-1)_33), ||S|| <= (P^-1)_11 and the cascade."""
    Pinv = _inv3(ex["P"])
    up = 1 + 1e-12
    Z = math.sqrt(float(Pinv[2][2])) * up
    S_direct = float(Pinv[0][0]) * up
    k1, k2 = float(k[0]), float(k[1])
    c = Z + float(Lq)
    if k2 > 0:
        sq = (-k1 + math.sqrt(k1 * k1 + 4 * k2 * c)) / (2 * k2)
        S_casc = sq * sq * up
    else:
        S_casc = (c / k1) ** 2 * up
    kind = "direct" if S_direct <= S_casc else "cascade"
    return {"Z": Z, "S": min(S_direct, S_casc), "kind": kind, "S_direct": S_direct, "S_cascade": S_casc}


def _inv3(P):
    a, b, c = P[0]
    d, e, f = P[1]
    g, h, i = P[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    adj = [[e * i - f * h, c * h - b * i, b * f - c * e],
           [f * g - d * i, a * i - c * g, c * d - a * f],
           [d * h - e * g, b * g - a * h, a * e - b * d]]
    return [[v / det for v in row] for row in adj]


# ============================================================================ the family
class EllipsoidFamily:
    """Attractive invariant ellipsoid for the bounded disturbance ||xi|| <= L."""

    name: ClassVar[str] = "ellipsoid"

    def certify(self, gains: Gains, disturbance: Disturbance, *, minimise: str = "S",
                x0: Any = None, solver: str = "CLARABEL", bisect_steps: int = 7,
                **_ignored: Any) -> MethodResult:
        if minimise not in ("S", "Z"):
            raise BadInputError(f"minimise must be 'S' or 'Z', got {minimise!r}")
        t_start = time.perf_counter()
        nz = Normalisation.of(gains, disturbance.L)
        k = nz.k
        if k[1] == 0 and k[3] == 0:
            return MethodResult(self.name, Verdict.UNKNOWN,
                                "With k2 = k4 = 0 this certificate cannot exist: the r^2 entry of the "
                                "unweighted block is alpha2*p22 >= 0 and no multiplier reaches it, so a "
                                "strict LMI with P > 0 is impossible (theory-sound.md, 'k2 = k4 = 0'). "
                                "Practical stability is not disproved; use k2 > 0 or k4 > 0.",
                                {"verdict": "unknown", "reason": "structural: k2 = k4 = 0",
                                 "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": False}})
        sdp_z = _sdp(2, nz.d2)
        n0, s0t = sdp_z.n_solves, sdp_z.solver_seconds
        kap = nz.kappa
        k3n = float(kap[2])
        k23 = float(kap[1]) * float(kap[2])
        alphas = [(r1 * k3n, r2 * k23) for r2 in ALPHA2_RATIOS for r1 in ALPHA1_RATIOS]
        statuses: dict = {}
        # --- 1. alpha scan at a probe level on Z (normalised units: Z in units of L)
        probe = 1.05 ** 2
        best = None
        for a1, a2 in alphas:
            out, lam, vals = sdp_z.run(kap, a1, a2, probe, solver)
            statuses[out.raw_status] = statuses.get(out.raw_status, 0) + 1
            if lam is not None and (best is None or lam > best[0]):
                best = (lam, a1, a2)
        if best is None:
            # nothing solved at the probe: try a loose level once per alpha
            for a1, a2 in alphas:
                out, lam, vals = sdp_z.run(kap, a1, a2, 100.0, solver)
                statuses[out.raw_status] = statuses.get(out.raw_status, 0) + 1
                if lam is not None and (best is None or lam > best[0]):
                    best = (lam, a1, a2)
        if best is None:
            return self._unknown("the solver returned no solved point for any alpha", statuses,
                                 t_start, sdp_z, n0, s0t)
        _, a1, a2 = best
        # --- 2. bisection on the level of (P^-1)_33, keeping the best VERIFIED point
        lo, hi = 1.0, 1.05
        cand = self._try(nz, sdp_z, a1, a2, hi ** 2, solver, statuses)
        while cand is None and hi < 1e4:
            lo, hi = hi, hi * 3.0
            cand = self._try(nz, sdp_z, a1, a2, hi ** 2, solver, statuses)
        if cand is None:
            return self._unknown("no solved point passed the margin and the exact re-check "
                                 f"(alpha1~={a1:.3g}, alpha2~={a2:.3g} normalised)", statuses,
                                 t_start, sdp_z, n0, s0t)
        for _ in range(bisect_steps):
            mid = 0.5 * (lo + hi)
            c2 = self._try(nz, sdp_z, a1, a2, mid ** 2, solver, statuses)
            if c2 is not None:
                hi, cand = mid, c2
            else:
                lo = mid
        cert, report = cand
        return self._result(gains, disturbance, cert, report, statuses, t_start, sdp_z, n0, s0t,
                            x0, minimise)

    # ------------------------------------------------------------------ internals
    def _try(self, nz, sdp, a1, a2, level, solver, statuses):
        out, lam, vals = sdp.run(nz.kappa, a1, a2, level, solver)
        statuses[out.raw_status] = statuses.get(out.raw_status, 0) + 1
        if lam is None or lam < ACCEPT_MARGIN:
            return None
        ex = self._exact_data(nz, vals, a1, a2)
        rep = verify_exact_data(ex)
        if not rep["passed"]:
            statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
            return None
        return self._certificate(nz, ex), rep

    @staticmethod
    def _exact_data(nz, vals, a1, a2) -> dict:
        Ptq = V.to_fraction((vals["Pt"] + vals["Pt"].T) / 2, MAX_DEN)
        Pt = [[Ptq[i, j] for j in range(3)] for i in range(3)]
        c = [Fraction(float(v)).limit_denominator(MAX_DEN) for v in vals["c"]]
        tau = [max(Fraction(0), Fraction(float(v)).limit_denominator(MAX_DEN)) for v in vals["tau"]]
        a1q = Fraction(a1).limit_denominator(MAX_DEN)
        a2q = Fraction(a2).limit_denominator(MAX_DEN)
        ph = physical_from_normalised(nz, Pt, c, tau, a1q, a2q)
        dz = nz.dz()
        return {"k": nz.k, "L": nz.L, "alpha1": ph["alpha1"], "alpha2": ph["alpha2"], "P": ph["P"],
                "tau": ph["tau"], "N1": ph["N1"], "N2": ph["N2"], "x_scale": ph["x_scale"],
                "fw": ph["fw"], "fu": ph["fu"],
                "P_scale": (nz.sh * dz[0], nz.sh * nz.sh * dz[1], nz.L),
                "normalised": {"Pt": Pt, "c": c, "tau": tau, "alpha1": a1q, "alpha2": a2q}}

    @staticmethod
    def _certificate(nz, ex) -> EllipsoidCertificate:
        b = _bounds(ex, nz.k, nz.L)
        f = lambda M: np.array([[float(v) for v in r] for r in M])  # noqa: E731
        return EllipsoidCertificate(P=f(ex["P"]), alpha1=float(ex["alpha1"]), alpha2=float(ex["alpha2"]),
                                    S_norm=b["S"], Z_norm=b["Z"], L=float(nz.L), S_bound_kind=b["kind"],
                                    S_direct=b["S_direct"], S_cascade=b["S_cascade"],
                                    tau=tuple(float(t) for t in ex["tau"]), N1=f(ex["N1"]), N2=f(ex["N2"]),
                                    gains=tuple(float(x) for x in nz.k), exact=ex)

    def _unknown(self, why, statuses, t_start, sdp, n0, s0t) -> MethodResult:
        ev = {"verdict": "unknown", "reason": why, "solver_statuses": statuses,
              "n_solves": sdp.n_solves - n0, "seconds": time.perf_counter() - t_start,
              "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": False}}
        return MethodResult(self.name, Verdict.UNKNOWN, f"Not certified: {why}.", ev)

    def _result(self, gains, dist, cert, rep, statuses, t_start, sdp, n0, s0t, x0, minimise):
        ex = cert.exact
        ev = {
            "bounds": {"S_norm": cert.S_norm, "Z_norm": cert.Z_norm, "S_bound_kind": cert.S_bound_kind,
                       "S_direct": cert.S_direct, "S_cascade": cert.S_cascade},
            "P": cert.P.tolist(), "alpha1": cert.alpha1, "alpha2": cert.alpha2,
            "lemma1": {"gamma": cert.alpha2, "beta": cert.alpha2, "alpha1": cert.lam_min,
                       "alpha2": cert.lam_max},
            "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": bool(rep["exact"].passed),
                             "exact_margin": str(EXACT_MARGIN), "identity_exact": rep["identity"],
                             "min_float_slack": rep["min_float_slack"],
                             "blocks": [b.to_json() for b in rep["float"].blocks]},
            "multipliers": {"tau": list(cert.tau), "N1": cert.N1.tolist(), "N2": cert.N2.tolist()},
            "exact": {"P": V.fractions_to_json(to_array(ex["P"])),
                      "alpha1": str(ex["alpha1"]), "alpha2": str(ex["alpha2"]),
                      "tau": [str(t) for t in ex["tau"]], "L": str(ex["L"])},
            "minimise": minimise,
            "solver_statuses": statuses, "n_solves": sdp.n_solves - n0,
            "solver_seconds": sdp.solver_seconds - s0t,
            "seconds": time.perf_counter() - t_start,
        }
        if x0 is not None:
            S0v, Z0v = _split_x0(x0)
            ev["entry"] = {"V0": cert.V(S0v, Z0v), "level": 1.01,
                           "T_entry": cert.entry_time(S0v, Z0v, 1.01),
                           "note": "time after which V <= 1.01; inside, ||Z|| <= sqrt(1.01)*Z_norm"}
        reason = (f"Certified: {{V <= 1}} is invariant and attracting for every ||xi|| <= {dist.L:.4g}; "
                  f"ultimately ||Z|| <= {cert.Z_norm:.4g} and ||S|| <= {cert.S_norm:.4g} "
                  f"({cert.S_bound_kind} bound). Re-checked in float and exactly.")
        return MethodResult(self.name, Verdict.CERTIFIED, reason, ev, cert)

    def explain(self, gains: Gains, disturbance: Disturbance) -> str:
        nz = Normalisation.of(gains, disturbance.L)
        k1, k2, k3, k4 = gains.as_tuple()
        return "\n".join([
            "Ellipsoid certificate (bounded disturbance ||xi|| <= L).",
            f"  gains k = ({k1:g}, {k2:g}, {k3:g}, {k4:g}), L = {disturbance.L:.6g}",
            "  V = zeta^T (P (x) I3) zeta,  zeta = [S/||S||^(1/2); S; Z],  P > 0 (3x3)",
            "  r = ||S||, s = r^(1/2), u = S/r, a = u'Z, b = u'xi; x = (1, s, s^2, a, b, s b)",
            "  V' + (alpha1/s + alpha2)(V - 1) + (tau1/s + tau2 + tau3 s + tau4 s^2)(L^2 - ||xi||^2)",
            "     = (1/s) x'(Qw + N1)x + x'(Qu + N2)x + perpendicular terms   (N's vanish identically)",
            "  Qw + N1 < 0, Qu + N2 < 0, Pi_w < 0, Pi_u < 0  =>  V' <= -(alpha1/s + alpha2)(V - 1).",
            "  Bounds: ||Z|| <= sqrt((P^-1)_33); ||S|| <= min((P^-1)_11, r*), k1 r*^(1/2) + k2 r* = Zmax + L.",
            f"  normalised gains: kappa2 = k2 L/k1^2 = {float(nz.kappa[1]):.4g}, "
            f"kappa3 = k3/k1^2 = {float(nz.kappa[2]):.4g}, kappa4 = k4 L^2/k1^4 = {float(nz.kappa[3]):.4g}",
            f"  physical floor: ||Z|| bound >= L = {disturbance.L:.4g}; "
            f"||S|| can reach ~ (2L/k1)^2 = {(2 * disturbance.L / k1) ** 2:.4g}",
        ])


def _split_x0(x0):
    if isinstance(x0, dict):
        return np.asarray(x0["S"], float), np.asarray(x0["Z"], float)
    a = np.asarray(x0, dtype=float).ravel()
    if a.size == 6:
        return a[:3], a[3:]
    if isinstance(x0, (tuple, list)) and len(x0) == 2:
        return np.asarray(x0[0], float), np.asarray(x0[1], float)
    raise BadInputError("x0 must be (S0, Z0), a 6-vector or {'S': .., 'Z': ..}")
