"""The ``ellipsoid`` family: an attractive invariant ellipsoid for ||xi|| <= L.

V = zeta^T (P (x) I3) zeta with zeta = [S/||S||^(1/2); S; Z] and the certificate

    V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1)      for every ||xi|| <= L,

so {V <= 1} is invariant and attracts every trajectory.  Derivation, proofs and
the meaning of every block: ``docs/theory.md (Part II)``.

Pipeline of :meth:`EllipsoidFamily.certify`:

1. normalise the loop (S in units (L/k1)^2, Z in units L, time in L/k1^2),
   which leaves three gain parameters kappa2, kappa3, kappa4;
2. pick the structure(s) for the gain pattern (``forms_for``: 3-state, energy with
   alpha2 = 0 and p22 = kappa4 p33, or the 2-state Moreno-Osorio form for k2 = k4 = 0);
3. solve the SDP through compiled Clarabel conic data (``ellipsoid_conic``, built once per
   process and form): regula falsi on the level of (P^-1)_33 for the max-margin problem, a
   short search on alpha1 from a fixed start (no history: results do not depend on call order);
4. round the best float candidate to rationals, project it exactly onto the form's identities,
   map it *exactly* to physical units and re-check every block in float (eigenvalues) and
   exactly (LDL^T over Q), plus the multiplier identity, the declared zero rows (exact) and
   P > 0.  Only a point that passes every check is reported ``certified``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from gainsynth.errors import BadInputError
from gainsynth.families.base import MethodResult, Recheck, Verdict, build_options
from gainsynth.families.ellipsoid_conic import ConicEllipsoidSDP, Form, form_for
from gainsynth.families.ellipsoid_core import (X_EXPS_ELLIPSOID, combine, ellipsoid_blocks,
                                              multiplier_basis, multiplier_residual, to_array)
from gainsynth.gains import Disturbance, Gains, initial_state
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
#: Search: alpha1 = r kappa3 with r starting here (the optimum is ~0.7-1.0 over the grid we
#: measured, see theory.md §II.3), multiplicative steps, at most this many moves.
R1_DEFAULT = 0.5
#: alpha1/kappa3 starting points tried in turn when the first fails (measured on a 6 x 6 k1 x k3
#: grid, k1 5..50, k3 0.1..5: from 0.5 every point certifies; 0.8 missed 14 of them).
R1_FALLBACKS = (0.15, 0.05, 1.5)
ALPHA_STEP = 2.0
ALPHA_MOVES = 4
#: alpha2 = A2_RATIO kappa2 kappa3 in the 3-state form (the bound is insensitive to it).
A2_RATIO = 0.05
#: Target margin of the level search (>= ACCEPT_MARGIN) and its relative tolerance.
LAM_TARGET = 1.5e-9
LEVEL_RTOL = 1e-3
#: Float candidates that get the exact re-check, best first, before giving up.
MAX_EXACT_TRIES = 3


# ============================================================================ normalisation
@dataclass(frozen=True)
class Normalisation:
    """Exact rational change of units (see theory.md (Part II), section 'Normalisation')."""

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
    """Extra scale of the s^2 coordinate: the LMI forces p22 ~ kappa2^2 p33 (theory.md (Part II))."""
    if kappa2 >= 0.01:
        return Fraction(1)
    if kappa2 >= 0.001:
        return Fraction(10)
    return Fraction(100)


# ============================================================================ the compiled SDP
_CACHE: dict = {}


def _sdp(form: Form, d2: Fraction, which: int = 2) -> ConicEllipsoidSDP:
    """Compiled conic data (once per process and (form, d2, which))."""
    key = (form.key, d2, which)
    if key not in _CACHE:
        dz = (S0, S0 * S0 * d2, Fraction(1))
        _CACHE[key] = ConicEllipsoidSDP(dz, form, which)
    return _CACHE[key]


def forms_for(kappa) -> list:
    """Structures tried for these gains, best first (theory.md §II.2b).

    With k2, k4 > 0 the 3-state form comes first: its alpha2 > 0 gives Lemma 1's exponential
    estimate (gamma = beta = alpha2); the energy form (alpha2 = 0) is the fallback.
    """
    k2z, k4z = kappa[1] == 0, kappa[3] == 0
    if k2z and k4z:
        return [form_for("2-state", True, True)]
    if k4z:
        return [form_for("3-state", False, True)]
    if k2z:
        return [form_for("energy", True, False)]
    return [form_for("3-state", False, False), form_for("energy", False, False)]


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
    form: str = "3-state"
    S_direct: float = math.inf
    S_cascade: float = math.inf
    tau: tuple = ()
    N1: np.ndarray | None = None
    N2: np.ndarray | None = None
    gains: tuple = ()
    exact: dict = field(default_factory=dict, repr=False)

    def _P_reduced(self) -> np.ndarray:
        """P on the coordinates the form uses ((s, a) for the 2-state form)."""
        if self.form == "2-state":
            return self.P[np.ix_((0, 2), (0, 2))]
        return self.P

    @property
    def lam_min(self) -> float:
        """lam_min of the (reduced) P: V >= lam_min ||zeta||^2 >= lam_min ||S||."""
        return float(np.linalg.eigvalsh(self._P_reduced()).min())

    @property
    def lam_max(self) -> float:
        return float(np.linalg.eigvalsh(self._P_reduced()).max())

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
        # The 2-state form's P has a zero s^2 row/column; V stays positive definite in (S, Z).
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
        """Lemma 1 data.  With alpha2 > 0: V' + gamma V <= beta outside {V <= 1}, gamma = beta =
        alpha2.  With alpha2 = 0 (energy / 2-state forms) gamma = beta = 0: the exponential
        estimate (57)/(59) is not available; the r^(-1/2) weight gives a finite entry time."""
        base = {"gamma": self.alpha2, "beta": self.alpha2, "alpha1": self.lam_min,
                "alpha2": self.lam_max, "available": self.alpha2 > 0}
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


def project_structure(nz, form, Pt, c, tau, a1q, a2q):
    """Make the rounded normalised solution satisfy the form's identities *exactly*.

    P pattern: p23 = 0, p22 = kappa4 p33 (normalised), and p12 = p22 = 0 (2-state); tau2 =
    tau4 = 0 in the 2-state form (its unweighted part is zero).  Then the multiplier
    coefficients c are corrected by the exact least-norm solution of the linear equations
    "every entry of a declared zero row vanishes" (entries are affine in c; solved in
    Fraction arithmetic).  Returns (Pt, c, tau) or (None, None, None) when inconsistent.
    The result is re-checked from scratch by verify_exact_data."""
    dz = nz.dz()
    kap = nz.kappa
    Pt = [row[:] for row in Pt]
    tau = list(tau)
    Pt[1][2] = Pt[2][1] = Fraction(0)
    Pt[1][1] = kap[3] * (dz[1] / dz[2]) ** 2 * Pt[2][2]
    if form.name == "2-state":
        Pt[0][1] = Pt[1][0] = Fraction(0)
        Pt[1][1] = Fraction(0)
        tau[1] = tau[3] = Fraction(0)
    basis = multiplier_basis(X_EXPS_ELLIPSOID)
    D = (Fraction(1), dz[0], dz[1], Fraction(1), Fraction(1), dz[0])
    P = [[Pt[i][j] / (dz[i] * dz[j]) for j in range(3)] for i in range(3)]

    def residual(cv):
        N1, N2 = combine(basis, list(cv), 0), combine(basis, list(cv), 1)
        bl = ellipsoid_blocks(kap, Fraction(1), a1q, a2q, P, tau, N1, N2, scale=D)
        return [bl[n][0][i][j] for n, rows in form.zero for i in rows for j in range(len(bl[n][0]))]

    entries = [(n, i, j) for n, rows in form.zero for i in rows
               for j in range(6 if n in ("weighted", "unweighted") else 2)]
    A = []
    for (n, i, j) in entries:
        if n == "weighted":
            A.append([D[i] * D[j] * basis[k][0][i, j] for k in range(len(basis))])
        elif n == "unweighted":
            A.append([D[i] * D[j] * basis[k][1][i, j] for k in range(len(basis))])
        else:
            A.append([Fraction(0)] * len(basis))
    r = residual(c)
    delta = _least_norm(A, [-v for v in r])
    if delta is None:
        return None, None, None
    c2 = [ci + di for ci, di in zip(c, delta)]
    if any(v != 0 for v in residual(c2)):
        return None, None, None
    return Pt, c2, tau


def _least_norm(A, b):
    """Exact least-norm solution of A x = b (Fractions), or None if inconsistent."""
    m = len(A)
    n = len(A[0]) if m else 0
    rows = [list(A[i]) + [b[i]] for i in range(m)]
    # independent rows by exact elimination (keeping the original rows)
    red, keep = [], []
    for i, row in enumerate(rows):
        v = row[:]
        for (pc, pr) in red:
            if v[pc] != 0:
                f = v[pc] / pr[pc]
                v = [x - f * y for x, y in zip(v, pr)]
        piv = next((c for c in range(n) if v[c] != 0), None)
        if piv is None:
            if v[n] != 0:
                return None
            continue
        red.append((piv, v))
        keep.append(i)
    if not keep:
        return [Fraction(0)] * n
    As = [A[i] for i in keep]
    bs = [b[i] for i in keep]
    k = len(As)
    G = [[sum(As[p][t] * As[q][t] for t in range(n)) for q in range(k)] + [bs[p]] for p in range(k)]
    G, _ = V.exact_rref(G, ncols=k)          # Gauss-Jordan on the (PD) Gram matrix
    y = [G[i][k] for i in range(k)]
    return [sum(As[p][t] * y[p] for p in range(k)) for t in range(n)]


def physical_from_normalised(nz: Normalisation, Pt, c, tau, a1, a2) -> dict:
    """Exact map of a rational normalised solution to physical units (theory.md (Part II))."""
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


def _reduce(blocks: dict, zero: dict) -> tuple:
    """Split off the rows a form declares identically zero: (reduced blocks, zero-row entries).

    A symmetric M with rows R exactly zero is <= 0 iff its principal submatrix on the other rows
    is; the caller proves the zero rows exactly and checks the rest with a margin."""
    out, zeros = {}, {}
    for name, (M, sense) in blocks.items():
        R = tuple(zero.get(name, ()))
        if not R:
            out[name] = (M, sense)
            continue
        n = M.shape[0]
        keep = [i for i in range(n) if i not in R]
        zeros[name] = [M[i, j] for i in R for j in range(n)] + [M[j, i] for i in R for j in range(n)]
        if keep:
            out[name] = (M[np.ix_(keep, keep)], sense)
    return out, zeros


def verify_exact_data(ex: dict) -> dict:
    """Float + exact re-check of exact (Fraction) certificate data.  Returns a report dict.

    ``ex["zero_rows"]`` (block -> row indices, optional) lists rows the certificate's form makes
    identically zero: they are proved to be exactly zero, and the margin checks run on the rest.
    """
    k = ex["k"]
    zero = {n: tuple(v) for n, v in (ex.get("zero_rows") or {}).items()}
    if ex.get("P_zero_rows"):
        zero["P"] = tuple(ex["P_zero_rows"])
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
    blocks_f.pop("tau")
    tau_q = blocks_q.pop("tau")
    red_f, zeros_f = _reduce(blocks_f, zero)
    red_q, zeros_q = _reduce(blocks_q, zero)
    fc = V.float_check(red_f, FLOAT_REL_MARGIN)
    xc = V.exact_check(red_q, EXACT_MARGIN)
    tc = V.exact_check({"tau": tau_q}, Fraction(0))
    zero_ok = all(Fraction(v) == 0 for vals in zeros_q.values() for v in vals)
    # the float rebuild of an exactly-zero row is zero up to rounding
    zero_f_ok = all(abs(float(v)) <= 1e-9 * max(1.0, _fnorm(blocks_f[n][0]))
                    for n, vals in zeros_f.items() for v in vals)
    res = multiplier_residual(ex["N1"], ex["N2"], X_EXPS_ELLIPSOID)
    ident = all(Fraction(v) == 0 for v in res.values())
    a_ok = ex["alpha1"] > 0 and ex["alpha2"] >= 0
    passed = fc.passed and xc.passed and tc.passed and ident and a_ok and zero_ok and zero_f_ok
    fails = fc.failures() + xc.failures + tc.failures
    if not zero_ok:
        fails.append("a row declared identically zero is not exactly zero")
    if not zero_f_ok:
        fails.append("a row declared identically zero is not zero in the float rebuild")
    if not ident:
        fails.append("multiplier identity r^-1/2 x'N1x + x'N2x == 0 does not hold exactly")
    if not a_ok:
        fails.append("alpha1 > 0 and alpha2 >= 0 required")
    return {"passed": passed, "float": fc, "exact": xc, "identity": ident, "failures": fails,
            "zero_rows": {n: list(v) for n, v in zero.items()}, "zero_rows_exact": zero_ok,
            "float_margin": FLOAT_REL_MARGIN, "exact_margin": EXACT_MARGIN,
            "min_float_slack": min(-b.extreme_eig if b.sense == "<=0" else b.extreme_eig
                                   for b in fc.blocks)}


def _fnorm(M) -> float:
    return float(np.max(np.abs(np.asarray(M, dtype=float)))) if np.size(M) else 0.0


def float_precheck(ex_float: dict, zero: dict) -> bool:
    """Cheap float-only screen of a candidate (same builder, float data); no claim is made."""
    blocks_f = build_check_blocks(*ex_float)
    blocks_f.pop("tau")
    red_f, _ = _reduce(blocks_f, zero)
    return V.float_check(red_f, FLOAT_REL_MARGIN).passed


def _bounds(ex: dict, k, Lq: Fraction) -> dict:
    """Bounds read off the exact P (theory.md §II.4).

    ||Z|| <= sqrt((P^-1)_33); ||S|| <= (P^-1)_11 (from s^2 = ||S||) and, in the 3-state form,
    ||S|| <= sqrt((P^-1)_22) (from zeta_2 = S): the smaller is the direct bound.  For the 2-state
    form (zero s^2 row/column) the inverse is that of the 2x2 block on (s, a).  Cascade:
    k1 r^(1/2) + k2 r = Zmax + L."""
    P = ex["P"]
    if P[1][1] == 0 and P[0][1] == 0 and P[1][2] == 0:
        a, b, d = P[0][0], P[0][2], P[2][2]
        det = a * d - b * b
        inv11, inv33, inv22 = d / det, a / det, None
    else:
        Pinv = _inv3(P)
        inv11, inv33, inv22 = Pinv[0][0], Pinv[2][2], Pinv[1][1]
    up = 1 + 1e-12
    Z = math.sqrt(float(inv33)) * up
    S_direct = float(inv11) * up
    if inv22 is not None:
        S_direct = min(S_direct, math.sqrt(float(inv22)) * up)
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
#: Structures the search may try (``forms_for`` orders them for the gains).
FORM_NAMES = ("3-state", "energy", "2-state")


@dataclass(frozen=True)
class EllipsoidOptions:
    """Options of the ``ellipsoid`` method.

    Parameters
    ----------
    x0 : sequence of 6 floats, optional
        Initial state (S1, S2, S3, Z1, Z2, Z3): the time after which V <= 1.01 is reported.
    bisect_steps : int
        Bisection steps of the level search (>= 1; more gives a slightly tighter bound).
    forms : str or sequence of str, optional
        Restrict the Lyapunov structures tried ("3-state", "energy", "2-state"); by default
        the gains decide.
    """

    x0: tuple[float, ...] | None = None
    bisect_steps: int = 5
    forms: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", initial_state("ellipsoid option x0", self.x0))
        if isinstance(self.bisect_steps, bool) or not isinstance(self.bisect_steps, int) or self.bisect_steps < 1:
            raise BadInputError(f"ellipsoid option bisect_steps must be an integer >= 1, got {self.bisect_steps!r}")
        if self.forms is not None:
            want = (self.forms,) if isinstance(self.forms, str) else tuple(self.forms)
            bad = [f for f in want if f not in FORM_NAMES]
            if bad or not want:
                raise BadInputError(f"ellipsoid option forms must name some of {', '.join(FORM_NAMES)}, "
                                    f"got {self.forms!r}")
            object.__setattr__(self, "forms", want)


class EllipsoidFamily:
    """Attractive invariant ellipsoid for the bounded disturbance ||xi|| <= L."""

    name: ClassVar[str] = "ellipsoid"

    Options: ClassVar[type] = EllipsoidOptions

    def certify(self, gains: Gains, disturbance: Disturbance, options: Any = None) -> MethodResult:
        """Search an attractive invariant ellipsoid, then re-check it exactly.

        Parameters
        ----------
        gains : Gains
        disturbance : Disturbance
            The bound ``L`` on ||xi||.
        options : EllipsoidOptions or mapping, optional

        Returns
        -------
        MethodResult
            ``certified`` only after the float and exact re-check, with both bounds (||S||, ||Z||);
            otherwise ``unknown`` with the reason (this family has no infeasibility proofs).
        """
        opts = build_options(EllipsoidOptions, self.name, options)
        x0, bisect_steps, forms = opts.x0, opts.bisect_steps, opts.forms
        t_start = time.perf_counter()
        nz = Normalisation.of(gains, disturbance.L)
        statuses: dict = {}
        cands = forms_for(nz.kappa)
        if forms is not None:
            cands = [f for f in cands if f.name in forms]
        tally = {"n": 0, "sec": 0.0, "exact_checks": 0}
        best = None
        tried = []
        for form in cands:
            sdp = _sdp(form, nz.d2)
            n0, s0 = sdp.n_solves, sdp.solver_seconds
            pts = self._search(nz, form, sdp, statuses, bisect_steps)
            tally["n"] += sdp.n_solves - n0
            tally["sec"] += sdp.solver_seconds - s0
            got = None
            for level, a1, a2, vals in pts:          # best float point first
                tally["exact_checks"] += 1
                got = self._verify_point(nz, form, vals, a1, a2, statuses)
                if got is not None:
                    break
            tried.append(form.name)
            if got is not None and (best is None or got[0].Z_norm < best[0].Z_norm):
                best = got + (form,)
                break                                  # forms are ordered best first
        if best is None:
            why = ("no solved point passed the margin and the exact re-check "
                   f"(forms tried: {', '.join(tried) or 'none'})")
            if nz.kappa[1] > 0 and nz.kappa[3] == 0:
                why += ("; k2 > 0 with k4 = 0 is a known gap of this family: to first order in "
                        "alpha2 the unweighted (s^2, a) minor needs |p23| > kappa2 p33 while "
                        "P > 0 needs |p23| < kappa2 p33 (theory.md §II.2b)")
            return self._unknown(why, statuses, t_start, tally)
        cert, report, form = best
        return self._result(gains, disturbance, cert, report, statuses, t_start, tally, x0, form)

    # ------------------------------------------------------------------ search
    def _search(self, nz, form, sdp, statuses, iters):
        """Float candidates (level, a1, a2, vals), best (smallest level) first.

        Regula falsi on the level t of (P^-1)_33 for the concave increasing margin
        lam*(t), then a short multiplicative search on alpha1/kappa3 from a fixed start
        (deterministic: independent of earlier calls)."""
        kap = [float(x) for x in nz.kappa]
        k2, k3, k4 = kap[1], kap[2], kap[3]
        a2 = A2_RATIO * k2 * k3 if form.name == "3-state" else 0.0
        # No warm start from earlier gain sets: a verdict and its bounds must not depend on
        # what else this process certified before (CI gates, sweeps in any order).
        r1 = R1_DEFAULT
        found: dict = {}

        keep = [i for i in range(3) if i not in form.p_zero]

        def achieved(vals):
            """(Pt^-1)_33 of the solution itself (<= the level asked for)."""
            Pk = vals["Pt"][np.ix_(keep, keep)]
            try:
                return float(np.linalg.inv(Pk)[-1, -1])
            except np.linalg.LinAlgError:
                return math.inf

        def lam(t, r):
            st, vals, lm, _ = sdp.solve((k2, k3, k4, r * k3, a2), level=t)
            statuses[st] = statuses.get(st, 0) + 1
            if vals is None:
                return None, t
            if lm >= ACCEPT_MARGIN:
                found[(t, r)] = vals
            return lm, min(t, achieved(vals))

        def root(r, t_hi, lam_hi=None, t_lo=1.0):
            """Bisection in sqrt(level); a feasible solve moves t_hi to the level it achieved.

            (lam*(t) is concave but nearly flat above the root and steep below it, so chords
            converge slowly; the achieved level of a max-margin solution is often far below
            the level asked for.)  t = 1 (||Z|| <= L) is never feasible (proved floor)."""
            if lam_hi is None:
                l_hi, a_hi = lam(t_hi, r)
            else:
                l_hi, a_hi = lam_hi, t_hi
            k = 0
            while (l_hi is None or l_hi < LAM_TARGET) and k < 10:
                t_lo = t_hi
                t_hi *= 2.0
                l_hi, a_hi = lam(t_hi, r)
                k += 1
            if l_hi is None or l_hi < LAM_TARGET:
                return None, None
            t_hi = max(a_hi, t_lo)
            for _ in range(iters):
                if t_hi - t_lo <= LEVEL_RTOL * t_hi:
                    break
                t = (0.5 * (math.sqrt(t_lo) + math.sqrt(t_hi))) ** 2
                lt, at = lam(t, r)
                if lt is not None and lt >= LAM_TARGET:
                    t_hi, l_hi = max(at, t_lo), lt
                else:
                    t_lo = t
            return t_hi, l_hi

        t_best, l_best = root(r1, 1.05 ** 2, t_lo=1.0)
        for r_try in (R1_DEFAULT, *R1_FALLBACKS):
            if t_best is not None:
                break
            if r_try == r1:
                continue
            r1 = r_try
            t_best, l_best = root(r1, 1.05 ** 2)
        if t_best is None:
            return []
        # alpha1: multiplicative pattern search at a slightly tighter level
        step = ALPHA_STEP
        moved = False
        for _ in range(ALPHA_MOVES):
            t_try = t_best * (1 - 4 * LEVEL_RTOL)
            better = None
            for f in ((step, 1 / step) if not moved else (step,)):
                lt, _ = lam(t_try, r1 * f)            # both directions compared on the first move
                if lt is not None and lt >= LAM_TARGET and (better is None or lt > better[1]):
                    better = (r1 * f, lt, f)
            if better is None:
                break
            r1, l_new, step = better[0], better[1], better[2]
            moved = True
            t_new, l_new = root(r1, t_try, l_new)
            if t_new is None:
                break
            t_best, l_best = t_new, l_new
        pts = sorted(((achieved(v), r * k3, a2, v) for (t, r), v in found.items()), key=lambda p: p[0])
        return pts[:MAX_EXACT_TRIES]

    def _verify_point(self, nz, form, vals, a1, a2, statuses):
        ex = self._exact_data(nz, form, vals, a1, a2)
        if ex is None:
            statuses["discarded_by_projection"] = statuses.get("discarded_by_projection", 0) + 1
            return None
        rep = verify_exact_data(ex)
        if not rep["passed"]:
            statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
            return None
        return self._certificate(nz, ex, form), rep

    @staticmethod
    def _exact_data(nz, form, vals, a1, a2) -> dict | None:
        Ptq = V.to_fraction((vals["Pt"] + vals["Pt"].T) / 2, MAX_DEN)
        Pt = [[Ptq[i, j] for j in range(3)] for i in range(3)]
        c = [Fraction(float(v)).limit_denominator(MAX_DEN) for v in vals["c"]]
        tau = [max(Fraction(0), Fraction(float(v)).limit_denominator(MAX_DEN)) for v in vals["tau"]]
        a1q = Fraction(a1).limit_denominator(MAX_DEN)
        a2q = Fraction(a2).limit_denominator(MAX_DEN) if form.name == "3-state" else Fraction(0)
        if form.name != "3-state":
            Pt, c, tau = project_structure(nz, form, Pt, c, tau, a1q, a2q)
            if Pt is None:
                return None
        ph = physical_from_normalised(nz, Pt, c, tau, a1q, a2q)
        dz = nz.dz()
        return {"k": nz.k, "L": nz.L, "alpha1": ph["alpha1"], "alpha2": ph["alpha2"], "P": ph["P"],
                "tau": ph["tau"], "N1": ph["N1"], "N2": ph["N2"], "x_scale": ph["x_scale"],
                "fw": ph["fw"], "fu": ph["fu"],
                "P_scale": (nz.sh * dz[0], nz.sh * nz.sh * dz[1], nz.L),
                "form": form.name, "zero_rows": {n: list(r) for n, r in form.zero},
                "P_zero_rows": list(form.p_zero),
                "normalised": {"Pt": Pt, "c": c, "tau": tau, "alpha1": a1q, "alpha2": a2q}}

    @staticmethod
    def _certificate(nz, ex, form=None) -> EllipsoidCertificate:
        b = _bounds(ex, nz.k, nz.L)
        f = lambda M: np.array([[float(v) for v in r] for r in M])  # noqa: E731
        return EllipsoidCertificate(P=f(ex["P"]), alpha1=float(ex["alpha1"]), alpha2=float(ex["alpha2"]),
                                    S_norm=b["S"], Z_norm=b["Z"], L=float(nz.L), S_bound_kind=b["kind"],
                                    S_direct=b["S_direct"], S_cascade=b["S_cascade"],
                                    tau=tuple(float(t) for t in ex["tau"]), N1=f(ex["N1"]), N2=f(ex["N2"]),
                                    gains=tuple(float(x) for x in nz.k), exact=ex,
                                    form=ex.get("form", "3-state"))

    def _unknown(self, why, statuses, t_start, tally) -> MethodResult:
        ev = {"verdict": "unknown", "reason": why, "solver_statuses": statuses,
              "n_solves": tally["n"], "solver_seconds": tally["sec"],
              "seconds": time.perf_counter() - t_start,
              "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": False}}
        return MethodResult(self.name, Verdict.UNKNOWN, f"Not certified: {why}.", ev)

    def _result(self, gains, dist, cert, rep, statuses, t_start, tally, x0, form):
        ex = cert.exact
        lem = cert.lemma1()
        ev = {
            "form": cert.form,
            "bounds": {"S_norm": cert.S_norm, "Z_norm": cert.Z_norm, "S_bound_kind": cert.S_bound_kind,
                       "S_direct": cert.S_direct, "S_cascade": cert.S_cascade},
            "P": cert.P.tolist(), "alpha1": cert.alpha1, "alpha2": cert.alpha2,
            "lemma1": lem,
            "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": bool(rep["exact"].passed),
                             "exact_margin": str(EXACT_MARGIN), "identity_exact": rep["identity"],
                             "zero_rows": rep["zero_rows"], "zero_rows_exact": rep["zero_rows_exact"],
                             "min_float_slack": rep["min_float_slack"],
                             "blocks": [b.to_json() for b in rep["float"].blocks]},
            "multipliers": {"tau": list(cert.tau), "N1": cert.N1.tolist(), "N2": cert.N2.tolist()},
            "exact": {"P": V.fractions_to_json(to_array(ex["P"])),
                      "alpha1": str(ex["alpha1"]), "alpha2": str(ex["alpha2"]),
                      "tau": [str(t) for t in ex["tau"]], "L": str(ex["L"]), "form": cert.form},
            "objective": "level of (P^-1)_33 (Z bound); the cascade S bound is increasing in it",
            "solver_statuses": statuses, "n_solves": tally["n"], "exact_checks": tally["exact_checks"],
            "solver_seconds": tally["sec"],
            "seconds": time.perf_counter() - t_start,
        }
        if x0 is not None:
            S0v, Z0v = np.asarray(x0[:3]), np.asarray(x0[3:])
            ev["entry"] = {"V0": cert.V(S0v, Z0v), "level": 1.01,
                           "T_entry": cert.entry_time(S0v, Z0v, 1.01),
                           "note": "time after which V <= 1.01; inside, ||Z|| <= sqrt(1.01)*Z_norm"}
        rate = ("V' <= -alpha1 ||S||^(-1/2) (V - 1) (alpha2 = 0: finite entry time, no exponential "
                "Lemma 1 estimate)" if cert.alpha2 == 0 else "V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1)")
        reason = (f"Certified ({cert.form} form): {{V <= 1}} is invariant and attracting for every "
                  f"||xi|| <= {dist.L:.4g}; ultimately ||Z|| <= {cert.Z_norm:.4g} and ||S|| <= "
                  f"{cert.S_norm:.4g} ({cert.S_bound_kind} bound); {rate}. Re-checked in float and exactly.")
        return MethodResult(self.name, Verdict.CERTIFIED, reason, ev, cert)

    # ---- certificate files (gainsynth.certfile) ----------------------------------------
    def certificate_data(self, result: MethodResult, gains: Gains, disturbance: Disturbance) -> dict | None:
        """Everything needed to re-check without a solver: exact rationals plus floats."""
        cert = result.certificate
        if result.verdict is not Verdict.CERTIFIED or cert is None or not cert.exact:
            return None
        return {"kind": "ellipsoid", "form": cert.form, "exact": _to_jsonable(cert.exact),
                "claimed": {"S_norm": cert.S_norm, "Z_norm": cert.Z_norm, "S_bound_kind": cert.S_bound_kind},
                "floats": {"P": np.asarray(cert.P, dtype=float).tolist(), "alpha1": cert.alpha1,
                           "alpha2": cert.alpha2, "tau": [float(t) for t in cert.tau],
                           "N1": None if cert.N1 is None else np.asarray(cert.N1, dtype=float).tolist(),
                           "N2": None if cert.N2 is None else np.asarray(cert.N2, dtype=float).tolist()}}

    def verify_data(self, data: dict, gains: Gains, disturbance: Disturbance) -> Recheck:
        """Re-derive ``certified``: rebuild every block exactly from the rational data and re-derive
        the claimed bounds from P.  Anything less re-derives ``unknown`` (no infeasibility proofs)."""
        if not isinstance(data, dict) or data.get("kind") != "ellipsoid":
            return Recheck(Verdict.UNKNOWN, "no ellipsoid certificate in the evidence")
        r = self._recheck(data, gains, disturbance)
        return Recheck(Verdict.CERTIFIED if r[0] else Verdict.UNKNOWN, r[1])

    @staticmethod
    def _recheck(data: dict, gains: Gains, disturbance: Disturbance) -> tuple[bool, str]:
        try:
            ex = _from_jsonable(data["exact"])
            claim = data["claimed"]
            S_claim, Z_claim = float(claim["S_norm"]), float(claim["Z_norm"])
            k = tuple(Fraction(v) for v in ex["k"])
            Lq = Fraction(ex["L"])
        except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
            return False, f"malformed ellipsoid data ({exc})"
        if k != tuple(gains.as_fractions()):
            return False, "the certificate's gains differ from the file's gains"
        if Lq < Fraction(disturbance.L):
            return False, f"the certificate covers ||xi|| <= {float(Lq):.6g} < the file's L = {disturbance.L:.6g}"
        try:
            rep = verify_exact_data(ex)
        except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError) as exc:
            return False, f"malformed ellipsoid data ({exc})"
        if not rep["passed"]:
            return False, "; ".join(rep["failures"][:3]) or "exact re-check failed"
        b = _bounds(ex, k, Lq)
        tol = 1e-9
        if Z_claim < b["Z"] * (1 - tol) or S_claim < b["S"] * (1 - tol):
            return False, (f"claimed bounds ||S|| <= {S_claim:.6g}, ||Z|| <= {Z_claim:.6g} do not follow "
                           f"from P (re-derived {b['S']:.6g}, {b['Z']:.6g})")
        return True, (f"every LMI block re-checked exactly (LDL^T) and in float; bounds re-derived from P: "
                      f"||S|| <= {b['S']:.6g} ({b['kind']}), ||Z|| <= {b['Z']:.6g}")

    def explain(self, gains: Gains, disturbance: Disturbance, options: Any = None) -> str:
        """The certificate's structure and the normalised gains, with the user's numbers."""
        build_options(EllipsoidOptions, self.name, options)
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


def _to_jsonable(x):
    """Fractions -> 'p/q' strings (ints stay JSON numbers: they are indices)."""
    if isinstance(x, Fraction):
        return {"q": str(x)}
    if isinstance(x, dict):
        return {str(k): _to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_to_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    return x


def _from_jsonable(x):
    if isinstance(x, dict):
        if set(x) == {"q"}:
            return Fraction(x["q"])
        return {k: _from_jsonable(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_from_jsonable(v) for v in x]
    return x
