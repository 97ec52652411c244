"""Exact check of the gsta decay inequality along the whole s-axis (theory.md (Part II) §II.8b).

Normalised units (k1 = L = 1, kappa = (1, beta, k3, 0)).  For V = [phi; Z]'(P (x) I3)[phi; Z],
P = [[p, q], [q, w]], phi = (r^-1/2 + beta) S, the derivative along (44) is exactly

    V' = 2 phi'(p rho + q a)(a + b - rho) - 2 k3 (q rho + w a) + 2 q g (||Z_perp||^2 + c ||Z_perp||)

(rho = s + beta s^2, phi' = 1/(2s) + beta, g = 1/s + beta, a = u'Z, b = u'xi).  With the multipliers
alpha~(s) phi'(V - 1) and tau~(s) phi'(1 - ||xi||^2), alpha~ = A_i / (1 + rho), tau~ = T_i on the
interval [s_i, s_(i+1)], the condition F~ := (V' + alpha~ phi'(V - 1) + tau~ phi'(1 - ||xi||^2)) / phi' <= 0
for every (a, b, ||Z_perp||, c) is: a 3x3 matrix in (1, a, b) and a 2x2 matrix in (||Z_perp||, c) are
negative semidefinite.  Multiplied by D = (1 + 2 beta s)(1 + rho) > 0 their entries are polynomials
in s with rational coefficients; negative definiteness is proved by Sylvester's criterion (every
leading minor of -M, in the order b, a, 1, positive) and each minor's positivity on the interval by
exact monotone bounds with bisection (:func:`positive_on`); the last interval may be [s_N, inf)
(checked in t = 1/s).  Nothing here uses floats.
"""
from __future__ import annotations

from fractions import Fraction

__all__ = ["poly_matrices", "minors", "positive_on", "check_interval", "check_curve"]

Poly = tuple  # coefficients, lowest degree first (Fractions)


def _add(*ps) -> Poly:
    n = max(len(p) for p in ps)
    return tuple(sum((p[i] for p in ps if i < len(p)), Fraction(0)) for i in range(n))


def _mul(*ps) -> Poly:
    out: Poly = (Fraction(1),)
    for p in ps:
        r = [Fraction(0)] * (len(out) + len(p) - 1)
        for i, x in enumerate(out):
            if x:
                for j, y in enumerate(p):
                    r[i + j] += x * y
        out = tuple(r)
    return out


def _c(x) -> Poly:
    return (Fraction(x),)


def _neg(p: Poly) -> Poly:
    return tuple(-x for x in p)


def poly_matrices(beta, k3, P, A, T) -> tuple[list, list]:
    """D F~ as polynomial matrices: (M_r on (1, a, b), M_p on (||Z_perp||, c)), D = (1+2 beta s)(1+rho)."""
    beta, k3, A, T = (Fraction(v) for v in (beta, k3, A, T))
    p, q, w = Fraction(P[0][0]), Fraction(P[0][1]), Fraction(P[1][1])
    s: Poly = (Fraction(0), Fraction(1))
    rho: Poly = (Fraction(0), Fraction(1), beta)
    e: Poly = (Fraction(1), 2 * beta)
    f: Poly = (Fraction(1), Fraction(1), beta)
    ef = _mul(e, f)
    rho2 = _mul(rho, rho)
    m11 = _add(_mul(ef, _add(_mul(_c(-2 * p), rho2), _c(T))), _mul(_c(-4 * k3 * q), s, rho, f),
               _mul(_c(A), e, _add(_mul(_c(p), rho2), _c(-1))))
    m12 = _add(_mul(ef, rho, _c(p - q)), _mul(_c(-2 * k3 * w), s, f), _mul(_c(A * q), e, rho))
    m13 = _mul(ef, rho, _c(p))
    m22 = _add(_mul(ef, _c(2 * q)), _mul(_c(A * w), e))
    m23 = _mul(ef, _c(q))
    m33 = _mul(ef, _c(-T))
    Mr = [[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]]
    h: Poly = (Fraction(1), beta)                      # 1 + beta s; g/phi' = 2h/e
    p11 = _add(_mul(_c(4 * q), h, f), _mul(_c(A * w), e))
    p12 = _mul(_c(2 * q), h, f)
    Mp = [[p11, p12], [p12, m33]]
    return Mr, Mp


def _det2(a, b, c, d) -> Poly:
    return _add(_mul(a, d), _neg(_mul(b, c)))


def minors(Mr, Mp) -> dict:
    """Leading minors of -M_r (order b, a, 1) and of -M_p (order c, ||Z_perp||) as polynomials."""
    c3 = _add(_mul(Mr[0][0], _det2(Mr[1][1], Mr[1][2], Mr[2][1], Mr[2][2])),
              _neg(_mul(Mr[0][1], _det2(Mr[1][0], Mr[1][2], Mr[2][0], Mr[2][2]))),
              _mul(Mr[0][2], _det2(Mr[1][0], Mr[1][1], Mr[2][0], Mr[2][1])))
    return {"r1": _neg(Mr[2][2]), "r2": _det2(Mr[1][1], Mr[1][2], Mr[2][1], Mr[2][2]), "r3": _neg(c3),
            "p1": _neg(Mp[1][1]), "p2": _det2(Mp[0][0], Mp[0][1], Mp[1][0], Mp[1][1])}


def _trim(p: Poly) -> Poly:
    n = len(p)
    while n > 1 and p[n - 1] == 0:
        n -= 1
    return p[:n]


def _lower(p: Poly, x0: Fraction, x1: Fraction) -> Fraction:
    """A lower bound of p on [x0, x1], 0 <= x0: c x^k >= c x0^k (c > 0) or c x1^k (c < 0)."""
    lo, a, b = Fraction(0), Fraction(1), Fraction(1)
    for c in p:
        lo += c * (a if c > 0 else b)
        a *= x0
        b *= x1
    return lo


def positive_on(p: Poly, x0, x1, depth: int = 14) -> bool:
    """Exact: p > 0 on [x0, x1] (x0 >= 0; x1 = None means [x0, inf), checked in t = 1/x)."""
    p = _trim(tuple(Fraction(c) for c in p))
    x0 = Fraction(x0)
    if x1 is None:
        if x0 <= 0:
            return False
        return positive_on(tuple(reversed(p)), Fraction(0), 1 / x0, depth)
    x1 = Fraction(x1)
    stack = [(x0, x1, 0)]
    while stack:
        a, b, d = stack.pop()
        if _lower(p, a, b) > 0:
            continue
        if d >= depth:
            return False
        m = (a + b) / 2
        stack += [(a, m, d + 1), (m, b, d + 1)]
    return True


def check_interval(beta, k3, P, A, T, s0, s1, depth: int = 14) -> list:
    """The minors that are not proved positive on [s0, s1] (s1 None: [s0, inf)); [] = proved."""
    if not (Fraction(A) > 0 and Fraction(T) > 0):
        return ["A > 0 and T > 0 required"]
    mins = minors(*poly_matrices(beta, k3, P, A, T))
    return [n for n, m in mins.items() if not positive_on(m, s0, s1, depth)]


def check_curve(beta, k3, P, curve: dict) -> list:
    """Failures of a curve certificate {breaks, A, T, tail}: intervals [breaks[i], breaks[i+1]]
    with (A[i], T[i]); breaks[0] = 0; with tail, one more (A, T) for [breaks[-1], inf)."""
    br = [Fraction(b) for b in curve["breaks"]]
    A, T = list(curve["A"]), list(curve["T"])
    n = len(br) - 1 + (1 if curve.get("tail") else 0)
    if not br or br[0] != 0 or any(b1 <= b0 for b0, b1 in zip(br, br[1:])) or len(A) != n or len(T) != n:
        return ["malformed curve (breaks must rise from 0; one (A, T) per interval)"]
    fails = []
    for i in range(n):
        s1 = br[i + 1] if i + 1 < len(br) else None
        bad = check_interval(beta, k3, P, A[i], T[i], br[i], s1)
        if bad:
            fails.append(f"interval [{float(br[i]):.4g}, {'inf' if s1 is None else f'{float(s1):.4g}'}]: "
                         f"minors {', '.join(bad)} not proved positive")
    return fails
