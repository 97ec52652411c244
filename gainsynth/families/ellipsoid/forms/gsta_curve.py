"""The gsta form's curve variant: k2 > 0, k4 = 0 without the energy outer argument (theory.md §II.8b).

Normalised units (k1 = L = 1).  Two curve certificates (``curve_poly``), both checked
exactly along the whole s-axis they cover:

* **outer**: P_o = [[p, -p], [-p, w]] (q = -p is forced for a P valid for every s), on [0, inf):
  {V_o <= 1} is invariant and attracts every trajectory; it lies in {s < sbar};
* **inner**: a general P on [0, sbar]: {V <= 1} is invariant, lies in {s < sbar}, and attracts
  every trajectory once it stays in {s < sbar}.  The bounds come from the inner P.

The SDPs (CVXPY + Clarabel) only propose P and the multipliers; :func:`verify_curve_data` decides.
"""
from __future__ import annotations

import math
import warnings
from fractions import Fraction
from typing import Any

import numpy as np

from gainsynth.families.ellipsoid.form import CheckReport, SearchLog
from gainsynth.families.schema import CertificateDataError, Schema
from gainsynth import verify as V
from gainsynth.solve import CLARABEL_NATIVE_DEFAULTS, SolveStatus, solve
from gainsynth.families.ellipsoid.forms.gsta import EXACT_MARGIN, FLOAT_REL_MARGIN, GstaForm, normalised_kappa
from gainsynth.families.ellipsoid.forms.curve_poly import check_curve, check_interval

__all__ = ["float_blocks", "solve_curve", "search_curve", "verify_curve_data", "rho_of", "sbar_for",
           "GstaCurveForm", "GSTA_CURVE"]

MAX_DEN = 10**12
#: alpha~ = A/(1 + rho): the grid of A tried (alpha~ -> A as s -> 0, ~ A/rho for large s).
A_GRID = (0.3, 0.1, 0.03, 0.01, 0.003)
LAM_TARGET = 1e-9
#: the outer curve's A / kappa3 grid (its margin is best near A = kappa3).
OUTER_A_GRID = (1.0, 3.0, 0.3)


def rho_of(beta, s):
    """rho = s + beta s^2 (exact for Fractions)."""
    return s + beta * s * s


def float_blocks(beta: float, k3: float, s: float, A: float):
    """Coefficient maps of F~(s) (scaled by diag(1/(1+rho), 1, 1)) and of the perpendicular block:
    affine in v = (p, q, w, tau); returns (R, Pp) with R[m], Pp[m] the matrices of v_m plus a constant."""
    rho = s + beta * s * s
    kr = 2 * k3 * s / (1 + 2 * beta * s)
    wp = 2 * (1 + beta * s) / (1 + 2 * beta * s)
    al = A / (1 + rho)
    d = np.array([1 / (1 + rho), 1.0, 1.0])
    R = np.zeros((5, 3, 3))
    Pp = np.zeros((5, 2, 2))
    # p
    R[0, 0, 0] = -2 * rho**2 + al * rho**2
    R[0, 0, 1] = R[0, 1, 0] = rho
    R[0, 0, 2] = R[0, 2, 0] = rho
    # q
    R[1, 0, 0] = -2 * kr * rho
    R[1, 0, 1] = R[1, 1, 0] = -rho + al * rho
    R[1, 1, 1] = 2
    R[1, 1, 2] = R[1, 2, 1] = 1
    Pp[1, 0, 0] = 2 * wp
    Pp[1, 0, 1] = Pp[1, 1, 0] = wp
    # w
    R[2, 0, 1] = R[2, 1, 0] = -kr
    R[2, 1, 1] = al
    Pp[2, 0, 0] = al
    # tau
    R[3, 0, 0] = 1
    R[3, 2, 2] = -1
    Pp[3, 1, 1] = -1
    # constant
    R[4, 0, 0] = -al
    R = R * d[None, :, None] * d[None, None, :]
    return R, Pp


_PROB: dict = {}


def solve_curve(beta, k3, A, samples, n_int, outer: bool, level: float, cap: float):
    """Max-margin SDP: P (q = -p if ``outer``), one tau per interval, F~ <= -lam at the samples
    [(s, interval)].  ``level`` caps (P^-1)_11 (outer) or (P^-1)_22 (inner), ``cap`` (P^-1)_11 (inner).
    Returns (lam, P, taus) or (None, None, None); nothing is trusted."""
    import cvxpy as cp
    p, q, w = cp.Variable(), cp.Variable(), cp.Variable()
    tau = cp.Variable(n_int, nonneg=True)
    lam = cp.Variable()
    cons = []
    if outer:
        cons.append(q == -p)
    for s, i in samples:
        R, Pp = float_blocks(beta, k3, s, A)
        v = [p, q, w, tau[i]]
        Er = sum(v[m] * R[m] for m in range(4)) + R[4]
        Ep = sum(v[m] * Pp[m] for m in range(4)) + Pp[4]
        wt = 1 / (1 + s + beta * s * s)        # the slack of F~ falls like 1/rho for large s
        cons += [-Er - lam * wt * np.eye(3) >> 0, -Ep - lam * wt * np.eye(2) >> 0]
    Pm = cp.bmat([[cp.reshape(p, (1, 1), order="C"), cp.reshape(q, (1, 1), order="C")],
                  [cp.reshape(q, (1, 1), order="C"), cp.reshape(w, (1, 1), order="C")]])
    e1, e2 = np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])
    cons += [Pm - lam * np.eye(2) >> 0, w <= 1 - 1e-6, lam <= 1, tau <= 1e6,
             cp.bmat([[np.array([[level]]), (e1 if outer else e2).T], [e1 if outer else e2, Pm]]) >> 0]
    if not outer:
        cons.append(cp.bmat([[np.array([[cap]]), e1.T], [e1, Pm]]) >> 0)
    prob = cp.Problem(cp.Maximize(lam), cons)
    with warnings.catch_warnings():          # an inaccurate solve is rejected by its status below
        warnings.simplefilter("ignore")
        outcome = solve(prob, "CLARABEL", **CLARABEL_NATIVE_DEFAULTS)     # never raises on a solver failure
    if outcome.status is not SolveStatus.SOLVED or lam.value is None:
        return None, None, None
    P = np.array([[p.value, q.value], [q.value, w.value]], dtype=float)
    return float(lam.value), P, np.maximum(np.asarray(tau.value, dtype=float), 0.0)


def _samples(breaks, tail):
    out = []
    for i, (a, b) in enumerate(zip(breaks, breaks[1:])):
        out += [(a, i), (math.sqrt(a * b) if a > 0 else b / 2, i), (b, i)]
    if tail:
        i = len(breaks) - 1
        out += [(breaks[-1] * f, i) for f in (1.0, 4.0, 30.0)]
    return out


def _bisect(beta, k3, A, samples, n, outer, cap, t_hi):
    """Smallest level (bisection in sqrt) with lam >= LAM_TARGET; (level, P, taus) or None."""
    best = None
    for _ in range(8):
        got = solve_curve(beta, k3, A, samples, n, outer, t_hi, cap)
        if got[0] is not None and got[0] >= LAM_TARGET:
            best = (t_hi,) + got[1:]
            break
        t_hi *= 16
    if best is None:
        return None
    lo, hi = 0.0, best[0]
    for _ in range(10):
        t = (0.5 * (math.sqrt(lo) + math.sqrt(hi))) ** 2
        got = solve_curve(beta, k3, A, samples, n, outer, t, cap)
        if got[0] is not None and got[0] >= LAM_TARGET:
            hi, best = t, (t,) + got[1:]
        else:
            lo = t
        if hi - lo <= 1e-2 * hi:
            break
    return best


def _q(x) -> Fraction:
    return Fraction(float(x)).limit_denominator(MAX_DEN)


def _exact_curve(beta, k3, P, A, taus, breaks, tail):
    """Rational curve data; a failing interval is split (twice at most) with T re-tried."""
    p = _q(P[0][0])
    q = -p if tail else _q(P[0][1])          # the outer curve's q = -p holds exactly
    Pq = [[p, q], [q, _q(P[1][1])]]
    bq = [Fraction(0)] + [_q(b) for b in breaks[1:]]
    Aq = _q(A)
    outB, outA, outT = [Fraction(0)], [], []
    n = len(bq) - 1 + (1 if tail else 0)

    def fits(s0, s1, T0):
        for f in (1, 2, 0.5, 4, 0.25):
            T = _q(max(T0, 1e-12) * f)
            if not check_interval(beta, k3, Pq, Aq, T, s0, s1):
                return T
        return None

    for i in range(n):
        s0, s1 = bq[i], (bq[i + 1] if i + 1 < len(bq) else None)
        parts = [(s0, s1)]
        for _ in range(3):
            res = [(a, b, fits(a, b, taus[i])) for a, b in parts]
            if all(r[2] is not None for r in res):
                break
            nxt = []
            for a, b, T in res:
                if T is None and b is not None:
                    m = (a + b) / 2 if a > 0 else b / 8
                    nxt += [(a, _q(m)), (_q(m), b)]
                else:
                    nxt.append((a, b))
            parts = nxt
        res = [(a, b, fits(a, b, taus[i])) for a, b in parts]
        if any(r[2] is None for r in res):
            return None
        for _a, b, T in res:
            outA.append(Aq)
            outT.append(T)
            if b is not None:
                outB.append(b)
    return {"P": Pq, "curve": {"breaks": outB, "A": outA, "T": outT, "tail": bool(tail)}}


def sbar_for(beta: Fraction, rho2: Fraction) -> Fraction:
    """A rational sbar with rho(sbar)^2 > rho2 (rho2 = (P_o^-1)_11), close to the root."""
    bf, rf = float(beta), math.sqrt(float(rho2)) * (1 + 1e-6)
    s = Fraction((-1 + math.sqrt(1 + 4 * bf * rf)) / (2 * bf)).limit_denominator(10**9)
    while rho_of(beta, s) ** 2 <= rho2:
        s *= 1 + Fraction(1, 10**6)
    return s


def _inv2(P):
    det = P[0][0] * P[1][1] - P[0][1] ** 2
    return [[P[1][1] / det, -P[0][1] / det], [-P[0][1] / det, P[0][0] / det]]


def search_curve(kappa) -> dict | None:
    """Outer then inner curve certificate (exact data, not yet verified as a whole) or None."""
    beta, k3 = kappa[1], kappa[2]
    bf, kf = float(beta), float(k3)
    top = 30 * max(1.0, 1 / bf) * max(1.0, 1 / math.sqrt(kf))
    ob = [0.0] + [top * 2.0 ** -j for j in range(24, -1, -1)]
    outer = None
    for A in OUTER_A_GRID:
        got = _bisect(bf, kf, A * kf, _samples(ob, True), len(ob), True, 0.0, 100.0)
        if got is None:
            continue
        ex = _exact_curve(beta, k3, got[1], A * kf, got[2], ob, True)
        if ex is not None:
            outer = ex
            break
    if outer is None:
        return None
    rho2 = _inv2(outer["P"])[0][0]
    sbar = sbar_for(beta, rho2)
    rb2 = float(rho_of(beta, sbar)) ** 2
    ib = [0.0] + [float(sbar) * 2.0 ** -j for j in range(14, -1, -1)]
    best = None
    for A in A_GRID:
        got = _bisect(bf, kf, A, _samples(ib, False), len(ib) - 1, False, rb2 * (1 - 1e-6), 4.0)
        if got is not None and (best is None or got[0] < best[0]):
            best = got + (A,)
    inner = None if best is None else _exact_curve(beta, k3, best[1], best[3], best[2], ib, False)
    if inner is None:
        inner = _restricted(outer, sbar)        # V_o itself on [0, sbar]: looser, still a certificate
    inner["curve"]["breaks"][-1] = sbar
    return {"outer": outer, "inner": inner, "sbar": sbar}


def _restricted(outer: dict, sbar: Fraction) -> dict:
    """The outer curve certificate restricted to [0, sbar] (each interval a subset of one of its own)."""
    c = outer["curve"]
    br = list(c["breaks"]) + [None]
    n = next(i for i in range(len(br) - 1) if br[i + 1] is None or br[i + 1] >= sbar)
    return {"P": [list(r) for r in outer["P"]],
            "curve": {"breaks": list(c["breaks"][:n + 1]) + [sbar], "A": list(c["A"][:n + 1]),
                      "T": list(c["T"][:n + 1]), "tail": False}}


def verify_curve_data(ex: dict) -> dict:
    """Exact check of a curve-variant gsta certificate (normalised kappa re-derived by the caller).

    Checks: both curves (every interval, exactly), P_o = [[p, -p], [-p, w]] and P > 0 with
    w_o, w < 1 (S = 0 argument), {V_o <= 1} and {V <= 1} inside {s < sbar}
    ((P^-1)_11 < rho(sbar)^2), the inner curve covering [0, sbar], and alpha <= A_i/(1 + rho(sbar)).
    """
    kap = ex["kappa"]
    beta, k3 = Fraction(kap[1]), Fraction(kap[2])
    fails: list = []
    sbar = Fraction(ex["sbar"])
    rb2 = rho_of(beta, sbar) ** 2
    for name in ("outer", "inner"):
        c = ex[name]
        P = [[Fraction(v) for v in r] for r in c["P"]]
        if P[0][1] != P[1][0]:
            fails.append(f"{name} P is not symmetric")
            continue
        if not (P[0][0] > 0 and P[0][0] * P[1][1] > P[0][1] ** 2 and P[1][1] < 1):
            fails.append(f"{name} P must be positive definite with p22 < 1 (normalised L = 1)")
            continue
        if _inv2(P)[0][0] >= rb2:
            fails.append(f"{{V_{name} <= 1}} is not inside {{s < sbar}}")
        cv = c["curve"]
        if name == "outer" and (P[0][1] != -P[0][0] or not cv.get("tail")):
            fails.append("outer P must have p12 = -p11 and its curve must reach infinity")
        if name == "inner" and (cv.get("tail") or Fraction(cv["breaks"][-1]) != sbar):
            fails.append("the inner curve must cover exactly [0, sbar]")
        fails += [f"{name}: {m}" for m in check_curve(beta, k3, P, cv)]
    a = Fraction(ex["alpha"])
    if not (a > 0 and all(a <= Fraction(Ai) / (1 + rho_of(beta, sbar)) for Ai in ex["inner"]["curve"]["A"])):
        fails.append("alpha must be positive and at most A_i/(1 + rho(sbar)) on the inner curve")
    if ex.get("P") != ex["inner"]["P"]:
        fails.append("P must be the inner curve's P")
    return {"passed": not fails, "failures": fails}


def exact_curve_gsta(k, Lq: Fraction, kappa, got: dict) -> dict:
    """Exact gsta data (variant "curve") of :func:`search_curve`'s result, for ``verify_gsta_data``."""
    kq = tuple(Fraction(v) for v in k)
    a = min(Fraction(Ai) for Ai in got["inner"]["curve"]["A"]) / (1 + rho_of(kappa[1], got["sbar"]))
    return {"form": "gsta", "variant": "curve", "k": kq, "L": Lq, "kappa": tuple(kappa),
            "P": got["inner"]["P"], "alpha": a, "sbar": got["sbar"], "outer": got["outer"],
            "inner": got["inner"], "alpha1": a * kq[0] / 2, "alpha2": a * kq[1], "tau": []}


#: Most pieces a stored curve may have (the genuine curves of the test fixture have 15 and 26; each
#: piece costs an exact positivity proof of bounded depth, so this caps the re-check's time).
MAX_CURVE_PIECES = 64


def _curve(obj, where: str, n_P: int = 2) -> dict:
    c = Schema(obj, where, ("P", "curve"))
    cv = Schema(c.raw("curve"), f"{where}.curve", ("breaks", "A", "T", "tail"))
    tail = cv.raw("tail")
    if not isinstance(tail, bool):
        raise CertificateDataError(f"{where}.curve.tail must be true or false")
    curve: dict[str, Any] = {"breaks": cv.vector("breaks", None), "A": cv.vector("A", None),
                             "T": cv.vector("T", None), "tail": tail}
    out = {"P": c.matrix("P", n_P), "curve": curve}
    if len(curve["A"]) > MAX_CURVE_PIECES:
        raise CertificateDataError(f"{where}.curve has more than {MAX_CURVE_PIECES} pieces")
    return out


def _verify_curve(ex: dict) -> dict:
    """Exact curve checks (:func:`verify_curve_data`) plus P > 0 of both P (float and exact)."""
    rep = verify_curve_data(ex)
    Ps = {n: np.array(ex[n]["P"], dtype=object) for n in ("inner", "outer")}
    bq: dict[str, Any] = {f"P_{n}": (M, ">=0") for n, M in Ps.items()}
    bf: dict[str, Any] = {n: (np.array(M, dtype=float), s) for n, (M, s) in bq.items()}
    fc, xc = V.float_check(bf, FLOAT_REL_MARGIN), V.exact_check(bq, EXACT_MARGIN)
    fails = rep["failures"] + fc.failures() + xc.failures
    return {"passed": not fails, "failures": fails, "float": fc, "exact": xc}


class GstaCurveForm(GstaForm):
    """The gsta form's curve variant (theory.md §II.8b, opt-in: 20-70 s): a second V proves the region."""

    name = "gsta-curve"
    opt_in = True
    #: The plain gsta form misses it; the curve variant certifies it (tests/test_ellipsoid_gsta_curve.py).
    example = ((1.547, 4.468, 0.05714, 0.0), 1.062)

    def rebuild(self, stored: dict, k: tuple, Lq: Fraction) -> dict:
        st = Schema(stored, f"ellipsoid ({self.name})", ("P", "alpha", "sbar", "outer", "inner"),
                    ("form", "variant", "k", "L", "kappa", "alpha1", "alpha2", "tau"))
        kappa = normalised_kappa(k, Lq)
        alpha = st.rational("alpha")
        derived = {"variant": "curve", "k": list(k), "L": Lq, "kappa": list(kappa),
                   "alpha1": alpha * k[0] / 2, "alpha2": alpha * k[1], "tau": []}
        for key, value in derived.items():
            st.same(key, value)
        # files before the redesign called the curve variant by the gsta form's name
        if st.has("form") and st.raw("form") not in (GstaForm.name, self.name):
            raise CertificateDataError(f"ellipsoid ({self.name}).form differs from the form's name")
        return dict(derived, form=self.name, P=st.matrix("P", 2), alpha=alpha, sbar=st.rational("sbar"),
                    outer=_curve(st.raw("outer"), f"ellipsoid ({self.name}).outer"),
                    inner=_curve(st.raw("inner"), f"ellipsoid ({self.name}).inner"))

    def free_variables(self, ex: dict) -> dict:
        return {key: ex[key] for key in ("P", "alpha", "sbar", "outer", "inner")}

    def verify(self, ex: dict) -> CheckReport:
        rep = _verify_curve(ex)
        return CheckReport(rep["passed"], rep["failures"], EXACT_MARGIN, FLOAT_REL_MARGIN, rep["float"],
                           rep["exact"], min_float_slack=min(b.extreme_eig for b in rep["float"].blocks))

    def attempt(self, nz, log: SearchLog, check) -> tuple | None:
        """The slow curve search (theory.md §II.8b), then the re-check: ``(ex, report)`` or None."""
        import time
        t0 = time.perf_counter()
        got = search_curve(nz.kappa)
        log.solver_seconds += time.perf_counter() - t0
        log.tried.append(self.name)
        if got is None:
            return None
        return log.first_passing(self, [exact_curve_gsta(nz.k, nz.L, nz.kappa, got)], check)


GSTA_CURVE = GstaCurveForm()
