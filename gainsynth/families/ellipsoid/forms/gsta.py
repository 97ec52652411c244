"""The ``gsta`` form of the ellipsoid family: k2 > 0, k4 = 0 (theory.md (Part II) §II.8).

Normalised units throughout (k1 = L = 1: kappa = (1, kappa2, kappa3, 0), exact rationals).
With beta = kappa2, phi(S) = (r^-1/2 + beta) S = rho u, V = [phi; Z]' (P (x) I3) [phi; Z], P 2x2:

* **inner certificate**: on {r <= sbar^2}, kappa(r) = kappa3 / (1/2 + (3/2) beta s + beta^2 s^2)
  lies in [kappa(sbar), 2 kappa3] and the vertex LMIs (:func:`blocks`) give
  V' <= -alpha phi'(r) (V - 1) for every ||xi|| <= 1; {V <= 1} lies in the region when
  (P^-1)_11 < (sbar + beta sbar^2)^2;
* **outer argument** (:func:`outer_constants`): E~ = kappa3 ||S|| + ||Z||^2/2 - mu sigma(m) chi(||Z||)
  falls at a rate >= c wherever E~ >= ebar, so every trajectory ends in {r <= r_K}; the
  certificate needs r_K < sbar^2.

Everything the verdict rests on is rebuilt here from the gains and L in exact arithmetic
(:func:`verify_gsta`); the SDP (:func:`solve_inner`, CVXPY + Clarabel) only proposes P and alpha.
"""
from __future__ import annotations

import math
import time
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from gainsynth import verify as V
from gainsynth.solve import CLARABEL_NATIVE_DEFAULTS, SolveStatus, solve
from gainsynth.families.ellipsoid.bounds import with_energy
from gainsynth.families.ellipsoid.certificate import EllipsoidCertificate
from gainsynth.families.ellipsoid.form import Bounds, CheckReport, SearchLog
from gainsynth.families.schema import Schema

__all__ = ["kappa_at", "outer_constants", "best_outer", "blocks", "solve_inner", "verify_gsta",
           "gsta_bounds", "physical_P3", "normalised_kappa", "region", "search_gsta", "exact_gsta",
           "GstaForm", "GSTA"]

#: Margin of the exact check on the (normalised) blocks and the float check's relative margin.
EXACT_MARGIN = Fraction(1, 10**10)
FLOAT_REL_MARGIN = 1e-10
MAX_DEN = 10**12


def kappa_at(k3: Fraction, beta: Fraction, s: Fraction) -> Fraction:
    """kappa(s) = k3 / (1/2 + (3/2) beta s + beta^2 s^2): the gain of z' = -kappa phi' phi."""
    return k3 / (Fraction(1, 2) + Fraction(3, 2) * beta * s + beta * beta * s * s)


def outer_constants(k2: Fraction, k3: Fraction, mu: Fraction, sL: Fraction) -> dict | None:
    """Constants of the outer argument (normalised units, L = 1); None if a premise fails.

    Premises: sL + k2 sL^2 >= 1 (the tube {k1 s + k2 r < L} lies in {r < sL^2}), 0 < mu <= k3/2.
    Returns rationals: m_bar = 4 sL^2, d2 = 2 sL + 4 k2 sL^2 - 1 (> 0), Z0, c (the decay rate),
    ebar (E~ >= ebar => E~' <= -c) and r_K = (ebar + mu m_bar)/k3 (ultimately ||S|| <= r_K).
    """
    if not (k2 > 0 and k3 > 0 and sL > 0 and 0 < mu <= k3 / 2):
        return None
    if sL + k2 * sL * sL < 1:
        return None
    rL = sL * sL
    m_bar = 4 * rL
    d2 = 2 * sL + 4 * k2 * rL - 1
    Z0 = max(Fraction(1), 2 * mu * m_bar / d2, 4 * mu / k2)
    c = k3 * d2 / 2
    B = k3 + mu * m_bar * k3 / Z0 + c
    r_A = 4 * B / (k3 * k2)
    Z_A = 1 + B / mu
    ZB = max(Z_A, 2 * Z0)
    ebar = max(4 * k3 * rL + Z0 * Z0 / 2, k3 * r_A + ZB * ZB / 2) + mu * m_bar
    r_K = (ebar + mu * m_bar) / k3
    return {"sL": sL, "mu": mu, "m_bar": m_bar, "d2": d2, "Z0": Z0, "c": c, "B": B, "r_A": r_A,
            "Z_A": Z_A, "ebar": ebar, "r_K": r_K}


def _sL(k2: Fraction) -> Fraction:
    """A rational sL with sL + k2 sL^2 >= 1, close to the root."""
    root = (-1 + math.sqrt(1 + 4 * float(k2))) / (2 * float(k2))
    sL = Fraction(root).limit_denominator(10**9)
    while sL + k2 * sL * sL < 1:
        sL *= 1 + Fraction(1, 10**6)
    return sL


def best_outer(k2: Fraction, k3: Fraction) -> dict:
    """The smallest r_K over a fixed grid of mu = k3 2^-j and sL = (1, 1.5, 2) x the root."""
    base = _sL(k2)
    best = None
    for f in (Fraction(1), Fraction(3, 2), Fraction(2)):
        for j in range(1, 12):
            oc = outer_constants(k2, k3, k3 / 2**j, base * f)
            if oc is not None and (best is None or oc["r_K"] < best["r_K"]):
                best = oc
    assert best is not None
    return best


def _A(k3v) -> list:
    return [[-1, 1], [-k3v, 0]]


def blocks(P, alpha, kap_lo, kap_hi) -> dict:
    """The four LMI blocks (normalised units, L = 1), nested lists; each must be <= 0.

    N(kappa) = [[A'P + PA + alpha P, P e1], [e1'P, -alpha]] at both vertices, and the
    perpendicular blocks [[2 p12 w + alpha p22, p12 w], [p12 w, -alpha]] at w = 1, 2.
    """
    p11, p12, p22 = P[0][0], P[0][1], P[1][1]
    out = {}
    for name, kv in (("vertex_lo", kap_lo), ("vertex_hi", kap_hi)):
        A = _A(kv)
        M = [[sum(A[m][i] * P[m][j] + P[i][m] * A[m][j] for m in range(2)) + alpha * P[i][j]
              for j in range(2)] for i in range(2)]
        out[name] = [[M[0][0], M[0][1], p11], [M[1][0], M[1][1], p12], [p11, p12, -alpha]]
    for name, w in (("perp_w1", 1), ("perp_w2", 2)):
        out[name] = [[2 * p12 * w + alpha * p22, p12 * w], [p12 * w, -alpha]]
    return out


_PROBLEM: dict = {}


def _problem():
    """The inner SDP as a DPP CVXPY problem, compiled once per process (parameters: alpha, the
    kappa vertices, the level of (P^-1)_22 and the cap on (P^-1)_11)."""
    if "p" in _PROBLEM:
        return _PROBLEM["p"]
    import cvxpy as cp
    P = cp.Variable((2, 2), symmetric=True)
    lam = cp.Variable()
    par = {n: cp.Parameter(nonneg=True, name=n) for n in ("alpha", "kap_lo", "kap_hi", "level", "rho_cap")}
    cons = []
    Pl = [[P[0, 0], P[0, 1]], [P[1, 0], P[1, 1]]]
    for M in blocks(Pl, par["alpha"], par["kap_lo"], par["kap_hi"]).values():
        E = cp.bmat([[cp.reshape(e, (1, 1), order="C") for e in row] for row in M])
        cons.append(-(E + E.T) / 2 - lam * np.eye(len(M)) >> 0)
    e1, e2 = np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])
    cons += [P - lam * np.eye(2) >> 0,
             cp.bmat([[cp.reshape(par["rho_cap"], (1, 1), order="C"), e1.T], [e1, P]]) >> 0,
             cp.bmat([[cp.reshape(par["level"], (1, 1), order="C"), e2.T], [e2, P]]) >> 0,
             lam <= 1, cp.trace(P) <= 1e6]
    prob = cp.Problem(cp.Maximize(lam), cons)
    _PROBLEM["p"] = (prob, P, lam, par)
    return _PROBLEM["p"]


def solve_inner(kap_lo: float, kap_hi: float, alpha: float, level: float, rho_cap: float):
    """Max-margin SDP for P at fixed alpha, kappa vertices and level t >= (P^-1)_22.

    Returns (lam, P) or (None, None); nothing here is trusted (see :func:`verify_gsta`)."""
    prob, P, lam, par = _problem()
    for n, v in (("alpha", alpha), ("kap_lo", kap_lo), ("kap_hi", kap_hi), ("level", level),
                 ("rho_cap", rho_cap)):
        par[n].value = float(v)
    outcome = solve(prob, "CLARABEL", **CLARABEL_NATIVE_DEFAULTS)    # never raises on a solver failure
    if outcome.status is not SolveStatus.SOLVED or lam.value is None or P.value is None:
        return None, None
    return float(lam.value), np.array(P.value)


def _inv2(P):
    det = P[0][0] * P[1][1] - P[0][1] * P[1][0]
    return [[P[1][1] / det, -P[0][1] / det], [-P[1][0] / det, P[0][0] / det]]


def verify_gsta(ex: dict) -> dict:
    """Exact + float re-check of normalised gsta data (only + - * / on rationals).

    ``ex``: kappa (Fractions), P (2x2 Fractions), alpha, sbar, outer (mu, sL).  Rebuilds kappa(sbar),
    the four blocks (LDL^T with margin, and float eigenvalues), P > 0, the region
    (P^-1)_11 < (sbar + beta sbar^2)^2, and the outer constants with r_K < sbar^2.
    """
    kap = ex["kappa"]
    k2, k3 = Fraction(kap[1]), Fraction(kap[2])
    fails = []
    if not (kap[0] == 1 and kap[3] == 0 and k2 > 0 and k3 > 0):
        fails.append("the gsta form needs normalised gains (1, kappa2 > 0, kappa3 > 0, 0)")
        return {"passed": False, "failures": fails}
    P = [[Fraction(v) for v in row] for row in ex["P"]]
    alpha, sbar = Fraction(ex["alpha"]), Fraction(ex["sbar"])
    if P[0][1] != P[1][0]:
        fails.append("P is not symmetric")
    if not (alpha > 0 and sbar > 0):
        fails.append("alpha > 0 and sbar > 0 required")
    if fails:
        return {"passed": False, "failures": fails}
    kap_lo = kappa_at(k3, k2, sbar)
    bl = blocks(P, alpha, kap_lo, 2 * k3)
    bq: dict[str, Any] = {n: (np.array([[Fraction(v) for v in r] for r in M], dtype=object), "<=0")
                          for n, M in bl.items()}
    bq["P"] = (np.array(P, dtype=object), ">=0")
    bf: dict[str, Any] = {n: (np.array([[float(v) for v in r] for r in M]), s) for n, (M, s) in bq.items()}
    fc = V.float_check(bf, FLOAT_REL_MARGIN)
    xc = V.exact_check(bq, EXACT_MARGIN)
    fails += fc.failures() + xc.failures
    rho_bar = sbar + k2 * sbar * sbar
    region_ok = P[0][0] * P[1][1] - P[0][1] ** 2 > 0 and _inv2(P)[0][0] < rho_bar * rho_bar
    if not region_ok:
        fails.append("{V <= 1} is not inside the LMI region ((P^-1)_11 >= (sbar + beta sbar^2)^2)")
    oc = outer_constants(k2, k3, Fraction(ex["outer"]["mu"]), Fraction(ex["outer"]["sL"]))
    outer_ok = oc is not None and oc["r_K"] < sbar * sbar
    if not outer_ok:
        fails.append("the outer argument does not bring every trajectory into the LMI region "
                     "(r_K >= sbar^2 or a premise fails)")
    passed = fc.passed and xc.passed and region_ok and outer_ok
    return {"passed": passed, "failures": fails, "float": fc, "exact": xc, "outer": oc,
            "kappa_lo": kap_lo, "min_float_slack": min(-b.extreme_eig if b.sense == "<=0" else b.extreme_eig
                                                       for b in fc.blocks)}


def gsta_bounds(ex: dict, k, Lq: Fraction) -> dict:
    """Physical bounds from the normalised P: ||Z|| <= L sqrt((P^-1)_22); direct ||S|| from
    rho <= sqrt((P^-1)_11) (rho = s + beta r, normalised); cascade k1 r^1/2 + k2 r = Zmax + L."""
    P = [[Fraction(v) for v in row] for row in ex["P"]]
    Pi = _inv2(P)
    up = 1 + 1e-12
    k1, k2 = float(k[0]), float(k[1])
    L = float(Lq)
    Z = L * math.sqrt(float(Pi[1][1])) * up
    beta = float(ex["kappa"][1])
    rho = math.sqrt(float(Pi[0][0])) * up
    s_n = (-1 + math.sqrt(1 + 4 * beta * rho)) / (2 * beta)         # normalised s at rho
    S_direct = (s_n * s_n) * (L / k1) ** 2 * up
    c = Z + L
    sq = (-k1 + math.sqrt(k1 * k1 + 4 * k2 * c)) / (2 * k2)
    S_casc = sq * sq * up
    kind = "direct" if S_direct <= S_casc else "cascade"
    return {"Z": Z, "S": min(S_direct, S_casc), "kind": kind, "S_direct": S_direct, "S_cascade": S_casc,
            "S_cascade_plain": S_casc, "S_section": math.inf}


def physical_P3(P, k1: float, k2: float, L: float) -> np.ndarray:
    """V = zeta' (P3 (x) I3) zeta in the family's zeta = [S/||S||^1/2; S; Z] (rank 2):
    phi~ = (k1/L) phi(S) = (k1/L)(zeta1 + (k2/k1) zeta2), Z~ = Z/L."""
    T = np.array([[k1 / L, k2 / L, 0.0], [0.0, 0.0, 1.0 / L]])
    Pf = np.array([[float(v) for v in r] for r in P])
    return T.T @ Pf @ T


#: Margin the SDP must reach before a point is kept, and the level-search tolerance.
LAM_TARGET = 1e-8
LEVEL_RTOL = 1e-3
#: alpha/kappa3 grid of the outer search (the optimum sat at 0.3-1 on the cases measured).
ALPHA_GRID = tuple(10 ** (-2 + 0.5 * j) for j in range(6))


def normalised_kappa(k, Lq: Fraction) -> tuple:
    """Exact normalised gains (1, k2 L/k1^2, k3/k1^2, k4 L^2/k1^4) from physical gains and L."""
    k1, k2, k3, k4 = (Fraction(v) for v in k)
    return (Fraction(1), k2 * Lq / k1**2, k3 / k1**2, k4 * Lq**2 / k1**4)


def region(kappa) -> dict:
    """Outer constants, the region radius sbar (rational, sbar^2 > r_K) and kappa(sbar)."""
    k2, k3 = kappa[1], kappa[2]
    oc = best_outer(k2, k3)
    sbar = Fraction(math.sqrt(float(oc["r_K"])) * (1 + 1e-6)).limit_denominator(10**6)
    while sbar * sbar <= oc["r_K"]:
        sbar *= 1 + Fraction(1, 10**6)
    return {"outer": oc, "sbar": sbar, "kap_lo": kappa_at(k3, k2, sbar),
            "rho_bar": sbar + k2 * sbar * sbar}


def search_gsta(kappa, statuses: dict) -> tuple[dict, list]:
    """Float candidates (level, alpha, P) best first, for the exact check (deterministic)."""
    reg = region(kappa)
    k3 = float(kappa[2])
    kl, kh = float(reg["kap_lo"]), 2 * k3
    cap = float(reg["rho_bar"]) ** 2 * (1 - 1e-6)
    found = []

    def lam(t, a):
        lm, P = solve_inner(kl, kh, a, t, cap)
        statuses["Solved" if lm is not None else "other"] = statuses.get("Solved" if lm is not None else "other", 0) + 1
        if lm is not None and lm >= LAM_TARGET:
            found.append((float(np.linalg.inv(P)[1, 1]), a, P))
            return True
        return False

    def root(a, t_hi):
        k = 0
        while not lam(t_hi, a):
            t_hi *= 4
            k += 1
            if k > 8:
                return None
        t_lo = 1.0
        t_hi = min(t_hi, found[-1][0] * (1 + 1e-9))
        for _ in range(14):
            if t_hi - t_lo <= LEVEL_RTOL * t_hi:
                break
            t = (0.5 * (math.sqrt(t_lo) + math.sqrt(t_hi))) ** 2
            if lam(t, a):
                t_hi = max(found[-1][0] * (1 + 1e-9), t_lo)
            else:
                t_lo = t
        return t_hi

    scored = []
    for r in ALPHA_GRID:
        lm, _ = solve_inner(kl, kh, r * k3, 1e6, cap)
        statuses["Solved" if lm is not None else "other"] = statuses.get("Solved" if lm is not None else "other", 0) + 1
        if lm is not None and lm >= LAM_TARGET:
            scored.append((-lm, r))
    best_t, best_r = None, None
    for _, r in sorted(scored)[:2]:
        t = root(r * k3, 4.0)
        if t is not None and (best_t is None or t < best_t):
            best_t, best_r = t, r
    if best_t is None or best_r is None:
        return reg, []
    step = 2 ** 0.5
    for _ in range(3):                           # local alpha moves at a slightly tighter level
        moved = False
        for f in (step, 1 / step):
            t = root(best_r * f * k3, best_t)
            if t is not None and t < best_t * (1 - LEVEL_RTOL):
                best_t, best_r, moved = t, best_r * f, True
                break
        if not moved:
            break
    return reg, sorted(found, key=lambda c: c[0])[:3]


def exact_gsta(k, Lq: Fraction, reg: dict, alpha: float, P: np.ndarray) -> dict:
    """Exact data of a float candidate (normalised P and alpha rounded to rationals)."""
    Pq = V.to_fraction((P + P.T) / 2, MAX_DEN)
    Pn = [[Pq[0, 0], Pq[0, 1]], [Pq[0, 1], Pq[1, 1]]]
    aq = Fraction(alpha).limit_denominator(MAX_DEN)
    kq = tuple(Fraction(v) for v in k)
    return {"form": "gsta", "k": kq, "L": Lq, "kappa": normalised_kappa(kq, Lq), "P": Pn, "alpha": aq,
            "sbar": reg["sbar"], "outer": {"mu": reg["outer"]["mu"], "sL": reg["outer"]["sL"]},
            "alpha1": aq * kq[0] / 2, "alpha2": aq * kq[1], "tau": []}


#: What a gsta certificate stores: its free variables (normalised units).
GSTA_FREE = ("P", "alpha", "sbar", "outer")
#: Fields older files also stored; re-derived, and refused when they differ.
GSTA_DERIVED = ("form", "k", "L", "kappa", "alpha1", "alpha2", "tau")


class GstaForm:
    """The generalized-STA form for k2 > 0 = k4 (theory.md §II.8): V = [phi(S); Z]'(P (x) I3)[phi(S); Z]."""

    name: ClassVar[str] = "gsta"
    opt_in: ClassVar[bool] = False
    may_be_outer: ClassVar[bool] = True
    exact_margin: ClassVar[Fraction] = EXACT_MARGIN
    float_margin: ClassVar[float] = FLOAT_REL_MARGIN
    #: A gain set and L this form certifies.
    example: ClassVar[tuple] = ((10, 2, 5, 0), 1.0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def applies(self, kappa: tuple) -> bool:
        """k2 > 0 = k4 (normalised kappa2 > 0, kappa4 = 0)."""
        return kappa[1] > 0 and kappa[3] == 0

    def rebuild(self, stored: dict, k: tuple, Lq: Fraction) -> dict:
        st = Schema(stored, f"ellipsoid ({self.name})", GSTA_FREE, GSTA_DERIVED + ("variant",))
        kappa = normalised_kappa(k, Lq)
        alpha = st.rational("alpha")
        derived = {"form": "gsta", "k": list(k), "L": Lq, "kappa": list(kappa), "alpha1": alpha * k[0] / 2,
                   "alpha2": alpha * k[1], "tau": []}
        for key, value in derived.items():
            st.same(key, value)
        outer = Schema(st.raw("outer"), f"ellipsoid ({self.name}).outer", ("mu", "sL"))
        return dict(derived, form=self.name, P=st.matrix("P", 2), alpha=alpha, sbar=st.rational("sbar"),
                    outer={"mu": outer.rational("mu"), "sL": outer.rational("sL")})

    def free_variables(self, ex: dict) -> dict:
        return {key: ex[key] for key in GSTA_FREE}

    def verify(self, ex: dict) -> CheckReport:
        rep = verify_gsta(ex)
        return CheckReport(rep["passed"], rep["failures"], EXACT_MARGIN, FLOAT_REL_MARGIN, rep.get("float"),
                           rep.get("exact"), min_float_slack=rep.get("min_float_slack", -math.inf))

    def bounds(self, ex: dict) -> Bounds:
        b = gsta_bounds(ex, ex["k"], ex["L"])
        return with_energy(Bounds(b["S"], b["Z"], b["kind"], b["S_direct"], b["S_cascade"],
                                  {"S_cascade_plain": b["S_cascade_plain"], "S_section": b["S_section"]}),
                           ex["k"], ex["L"])

    def lyapunov_data(self, ex: dict) -> dict:
        """The exact data of V (normalised 2x2 P, alpha's)."""
        return ex

    def evidence(self, cert: EllipsoidCertificate) -> dict:
        """Objective, decay rate and the normalised P, alpha and LMI region."""
        ex = cert.exact
        outer = ({n: str(v) for n, v in ex["outer"].items()} if set(ex["outer"]) == {"mu", "sL"}
                 else {"P": V.fractions_to_json(np.array(ex["outer"]["P"], dtype=object))})
        return {"objective": "level of (P^-1)_22 of the gsta P (Z bound)",
                "rate": ("V = [phi(S); Z]'P[phi(S); Z], phi(S) = (||S||^(-1/2) + k2/k1) S; every trajectory enters "
                         "the region where V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) (energy argument) and "
                         "keeps it"),
                "gsta": {"P_normalised": V.fractions_to_json(np.array(ex["P"], dtype=object)),
                         "alpha": str(ex["alpha"]),
                         "sbar": str(ex["sbar"]), "outer": outer,
                         "region_S": float(ex["sbar"]) ** 2 * (float(ex["L"]) / float(ex["k"][0])) ** 2}}

    def certificate(self, ex: dict) -> EllipsoidCertificate:
        """The float certificate: V in the family's zeta (rank-2 P) and P2 on (phi, Z) (physical)."""
        b = self.bounds(ex)
        k1, k2, L = float(ex["k"][0]), float(ex["k"][1]), float(ex["L"])
        D = np.diag([k1 / L, 1 / L])
        P2 = D @ np.array([[float(v) for v in r] for r in ex["P"]]) @ D
        return EllipsoidCertificate(
            P=physical_P3(ex["P"], k1, k2, L), alpha1=float(ex["alpha1"]), alpha2=float(ex["alpha2"]), S_norm=b.S,
            Z_norm=b.Z, L=L, S_bound_kind=b.kind, S_direct=b.S_direct, S_cascade=b.S_cascade,
            gains=tuple(float(x) for x in ex["k"]), exact=ex, form=self.name, P2=P2, P_reduced=P2,
            attack_P=False, decay_region_S=float(ex["sbar"]) ** 2 * (L / k1) ** 2, outer_phase_note=(
                f"{self.name} form: V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) holds on the LMI region "
                "||S|| <= r_region, which every trajectory enters and keeps after a first phase (theory.md II.8); "
                "no envelope from t = 0 is claimed."))

    def attempt(self, nz, log: SearchLog, check) -> tuple | None:
        """Search (CVXPY) and re-check the candidates, best first: ``(ex, report)`` or None."""
        t0 = time.perf_counter()
        statuses: dict = {}
        reg, cands = search_gsta(nz.kappa, statuses)
        log.solver_seconds += time.perf_counter() - t0
        log.n_solves += sum(statuses.values())
        log.statuses.update(statuses)
        log.tried.append(self.name)
        return log.first_passing(self, (exact_gsta(nz.k, nz.L, reg, alpha, P) for _level, alpha, P in cands), check)


GSTA = GstaForm()
