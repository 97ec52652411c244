"""Block builders of the sound certificates (ellipsoid and finite-time families).

Everything here is written with ``+ - * /`` only, on nested Python lists, so
that the *same* builder produces

* float blocks (numpy),
* exact blocks (object arrays of :class:`fractions.Fraction`), and
* CVXPY expressions (for the SDP, through :func:`assemble_cvx`).

Notation (see ``docs/theory.md (Part II)``): r = ||S||, s = r^(1/2), u = S/r,
a = u^T Z, b = u^T xi, Z_perp = (I - u u^T) Z, xi_perp = (I - u u^T) xi,
zeta_r = (s, s^2, a).  The radial quadratic forms act on

    x = (1, s, s^2, a, b, s b)            (ellipsoid family)

and V-dot + (alpha1 r^(-1/2) + alpha2)(V - 1) + S-procedure terms equals
``r^(-1/2) x^T Qw x + x^T Qu x + [Z_perp; xi_perp]^T ((Pi_w r^(-1/2) + Pi_u) (x) I) [..]``.

This module imports neither a solver nor SymPy.
"""
from __future__ import annotations

from fractions import Fraction

from gainsynth._rational import mpq as _mpq
from functools import cache

import numpy as np

from gainsynth.verify import exact_nullspace

#: Exponents (of s, a, b) of the entries of x = (1, s, s^2, a, b).
X_EXPS_ELLIPSOID = ((0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1))
#: Exponents (of s, a, d) of x = (s, s^2, a, rho) with rho = s * d (finite-time family).
X_EXPS_FINITE_TIME = ((1, 0, 0), (2, 0, 0), (0, 1, 0), (1, 0, 1))


# ----------------------------------------------------------------------------- helpers
def zeros(n: int, m: int | None = None) -> list:
    m = n if m is None else m
    return [[0 for _ in range(m)] for _ in range(n)]


def as_lists(M) -> list:
    """Nested lists of the entries of a numpy array / CVXPY variable / lists."""
    if isinstance(M, list):
        return M
    shape = M.shape
    return [[M[i, j] for j in range(shape[1])] for i in range(shape[0])]


#: entry types that make an array exact (object dtype)
EXACT_TYPES = (Fraction, type(_mpq(1, 2)))


def to_array(M: list) -> np.ndarray:
    """Nested lists -> numpy array: object dtype (exact) when an entry is an exact non-integer
    rational (Fraction or gmpy2 mpq; kept as it is, ints become Fractions), else float.  A float
    beside exact entries raises TypeError (it would make the "exact" check prove rounded numbers)."""
    flat = [v for row in M for v in row]
    if any(isinstance(v, EXACT_TYPES) for v in flat):
        out = np.empty((len(M), len(M[0])), dtype=object)
        for i, row in enumerate(M):
            for j, v in enumerate(row):
                if isinstance(v, EXACT_TYPES):
                    out[i, j] = v
                elif isinstance(v, int):
                    out[i, j] = Fraction(v)
                else:          # a float (or mpfr) among exact entries is a rounded value: refuse it
                    raise TypeError(f"inexact entry {v!r} ({type(v).__name__}) in an exact matrix")
        return out
    return np.array(M, dtype=float)


def _sym(M: list) -> list:
    n = len(M)
    return [[_halfsum(M[i][j], M[j][i]) if i != j else M[i][i] for j in range(n)] for i in range(n)]


def _halfsum(x, y):
    """(x + y)/2 without leaving exact arithmetic: int + int gives a Fraction, not a float.

    (A plain ``/ 2`` turned structurally-zero int entries into float 0.0, and a later
    ``0.0 + Fraction`` is a *rounded float*: the exact builder must never produce one.)"""
    s = x + y
    if isinstance(s, int):
        return Fraction(s, 2)
    return s / 2


def _add(A: list, B: list) -> list:
    return [[A[i][j] + B[i][j] for j in range(len(A[0]))] for i in range(len(A))]


# ----------------------------------------------------------------------------- multipliers
@cache
def multiplier_basis(exps: tuple) -> tuple:
    """Exact basis of the pairs (N1, N2) of symmetric matrices with

        r^(-1/2) x^T N1 x + x^T N2 x == 0   identically,

    where x has the monomial entries ``exps`` (exponents of (s, ., .), s = r^(1/2)).
    Returns a tuple of (N1, N2) pairs of Fraction object arrays.

    The basis is computed by exact Gaussian elimination on the monomial
    coefficients (no floating point): each pair is an *identity*, not an
    approximation.
    """
    n = len(exps)
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    nvar = 2 * len(pairs)

    def mono(i, j, weighted):
        e = [exps[i][t] + exps[j][t] for t in range(len(exps[0]))]
        if weighted:
            e[0] -= 1
        return tuple(e)

    rows: dict = {}
    for w in (0, 1):
        for q, (i, j) in enumerate(pairs):
            col = w * len(pairs) + q
            m = mono(i, j, weighted=(w == 0))
            coef = Fraction(1 if i == j else 2)
            rows.setdefault(m, {})[col] = rows.setdefault(m, {}).get(col, 0) + coef
    A = [[Fraction(r.get(c, 0)) for c in range(nvar)] for r in rows.values()]
    null = exact_nullspace(A)
    out = []
    for vec in null:
        N1, N2 = zeros(n), zeros(n)
        for q, (i, j) in enumerate(pairs):
            N1[i][j] = N1[j][i] = vec[q]
            N2[i][j] = N2[j][i] = vec[len(pairs) + q]
        out.append((to_array([[Fraction(v) for v in r] for r in N1]),
                    to_array([[Fraction(v) for v in r] for r in N2])))
    return tuple(out)


def multiplier_residual(N1, N2, exps: tuple) -> dict:
    """Monomial coefficients of r^(-1/2) x^T N1 x + x^T N2 x (all zero for an identity)."""
    n = len(exps)
    res: dict = {}
    for w, N in ((1, N1), (0, N2)):
        for i in range(n):
            for j in range(n):
                e = [exps[i][t] + exps[j][t] for t in range(len(exps[0]))]
                if w:
                    e[0] -= 1
                key = tuple(e)
                res[key] = res.get(key, 0) + N[i][j]
    return res


def combine(basis: tuple, coeffs, which: int):
    """sum_k coeffs[k] * basis[k][which] as nested lists (works for cvxpy coeffs too)."""
    n = basis[0][0].shape[0]
    out = zeros(n)
    for k, pair in enumerate(basis):
        B = pair[which]
        ck = coeffs[k]
        for i in range(n):
            for j in range(n):
                if B[i, j] != 0:
                    out[i][j] = out[i][j] + ck * _num(B[i, j], ck)
    return out


def _num(v: Fraction, like):
    """Fraction -> the arithmetic of ``like`` (Fraction stays exact; float/cvxpy get float)."""
    if isinstance(like, EXACT_TYPES):
        return v
    return float(v)


# ----------------------------------------------------------------------------- ellipsoid blocks
def radial_matrices(k):
    """A_w, A_u (3 x 4, acting on eta = (s, s^2, a, b)) of the radial split.

    d/dt zeta_r (radial part) = r^(-1/2) A_w eta + A_u eta   (see theory.md (Part II)).
    """
    k1, k2, k3, k4 = k
    half = _half(k1)
    Aw = [[-k1 * half, -k2 * half, half, half],
          [0, 0, 0, 0],
          [-k3, 0, 0, 0]]
    Au = [[0, 0, 0, 0],
          [-k1, -k2, 1, 1],
          [0, -k4, 0, 0]]
    return Aw, Au


def _half(like):
    return Fraction(1, 2) if isinstance(like, EXACT_TYPES) else 0.5


def _twice_PA(P, A) -> list:
    """2 P A for P 3x3 and A 3x4 (lists), skipping exact zeros of A so Fractions stay exact."""
    out = []
    for i in range(3):
        row = []
        for j in range(4):
            g = 0
            for m in range(3):
                if not _is_zero(A[m][j]):
                    g = g + P[i][m] * A[m][j]
            row.append(2 * g)
        out.append(row)
    return out


def _radial_form(P, A, alpha, tau0, tau1, L2):
    """x^T Q x = 2 zeta_r^T P A eta + alpha (zeta_r^T P zeta_r - 1)
                 + tau0 (L2 - b^2) + tau1 s^2 (L2 - b^2)        on x = (1, s, s^2, a, b, s b)."""
    n = len(X_EXPS_ELLIPSOID)
    Q = zeros(n)
    PA = _twice_PA(P, A)
    for i in range(3):
        for j in range(4):
            Q[1 + i][1 + j] = Q[1 + i][1 + j] + PA[i][j]
    Q = _sym(Q)
    for i in range(3):
        for j in range(3):
            Q[1 + i][1 + j] = Q[1 + i][1 + j] + alpha * P[i][j]
    Q[0][0] = Q[0][0] - alpha + tau0 * L2
    Q[4][4] = Q[4][4] - tau0
    Q[1][1] = Q[1][1] + tau1 * L2
    Q[5][5] = Q[5][5] - tau1
    return Q


def _is_zero(v) -> bool:
    return isinstance(v, (int, float) + EXACT_TYPES) and v == 0


def ellipsoid_forms(k, L2, alpha1, alpha2, P, tau):
    """The four quadratic forms of the bounded-disturbance certificate, without multipliers.

    ``tau = (tau1, tau2, tau3, tau4)`` are the S-procedure multipliers of
    (tau1 r^(-1/2) + tau2 + tau3 r^(1/2) + tau4 r)(L^2 - ||xi||^2) >= 0.
    Returns (Qw, Qu, Pi_w, Pi_u) as nested lists; P is 3x3 (nested lists or array).
    The tau3, tau4 parts of the orthogonal terms are <= 0 and are dropped (sound).
    """
    P = as_lists(P)
    tau1, tau2, tau3, tau4 = tau
    Aw, Au = radial_matrices(k)
    Qw = _radial_form(P, Aw, alpha1, tau1, tau3, L2)
    Qu = _radial_form(P, Au, alpha2, tau2, tau4, L2)
    Piw = [[2 * P[0][2] + alpha1 * P[2][2], P[0][2]], [P[0][2], -tau1]]
    Piu = [[2 * P[1][2] + alpha2 * P[2][2], P[1][2]], [P[1][2], -tau2]]
    return Qw, Qu, Piw, Piu


def ellipsoid_blocks(k, L2, alpha1, alpha2, P, tau, N1, N2, scale=None) -> dict:
    """All blocks of the ellipsoid certificate: name -> (nested-list matrix, sense).

    ``scale`` = (d0..d5) applies the congruence diag(d) Q diag(d) to the radial
    blocks (a change of units of x; definiteness is unchanged) and (d3, d4) to
    the orthogonal ones.  Only + - * / are used.
    """
    Qw, Qu, Piw, Piu = ellipsoid_forms(k, L2, alpha1, alpha2, P, tau)
    Qw = _add(Qw, as_lists(N1))
    Qu = _add(Qu, as_lists(N2))
    if scale is not None:
        Qw = _congruence(Qw, scale)
        Qu = _congruence(Qu, scale)
        Piw = _congruence(Piw, (scale[3], scale[4]))
        Piu = _congruence(Piu, (scale[3], scale[4]))
    return {"weighted": (Qw, "<=0"), "unweighted": (Qu, "<=0"),
            "perp_weighted": (Piw, "<=0"), "perp_unweighted": (Piu, "<=0")}


def _congruence(Q: list, d) -> list:
    n = len(Q)
    return [[Q[i][j] * d[i] * d[j] for j in range(n)] for i in range(n)]


# ----------------------------------------------------------------------------- finite-time blocks
def finite_time_forms(k, Ldot2, P, tau, eps):
    """Quadratic forms of the finite-time certificate (Lipschitz disturbance).

    Coordinates x = (s, s^2, a, rho_r), a = u^T W, W = Z + xi, rho = r^(1/2) xi_dot.
    V-dot + eps r^(-1/2)(s^2 + s^4 + a^2 + ||W_perp||^2) + tau r^(-1/2)(Ldot2 s^2 - ||rho||^2)
        = r^(-1/2) x^T Qw x + x^T Qu x + [W_perp; rho_perp]^T ((r^(-1/2) Pi_w + Pi_u) (x) I) [..].
    """
    P = as_lists(P)
    k1, k2, k3, k4 = k
    half = _half(k1)
    # weighted:  d zeta_r = r^(-1/2) Aw [s, s^2, a, rho] + Au [...]
    Aw = [[-k1 * half, -k2 * half, half, 0],
          [0, 0, 0, 0],
          [-k3, 0, 0, 1]]
    Au = [[0, 0, 0, 0],
          [-k1, -k2, 1, 0],
          [0, -k4, 0, 0]]
    Qw, Qu = zeros(4), zeros(4)
    for Q, A in ((Qw, Aw), (Qu, Au)):
        PA = _twice_PA(P, A)
        for i in range(3):
            for j in range(4):
                Q[i][j] = Q[i][j] + PA[i][j]
    Qw, Qu = _sym(Qw), _sym(Qu)
    Qw[0][0] = Qw[0][0] + eps + tau * Ldot2
    Qw[1][1] = Qw[1][1] + eps
    Qw[2][2] = Qw[2][2] + eps
    Qw[3][3] = Qw[3][3] - tau
    Piw = [[2 * P[0][2] + eps, P[2][2]], [P[2][2], -tau]]
    Piu = [[2 * P[1][2]]]
    return Qw, Qu, Piw, Piu


def finite_time_blocks(k, Ldot2, P, tau, eps, N1, N2, scale=None) -> dict:
    Qw, Qu, Piw, Piu = finite_time_forms(k, Ldot2, P, tau, eps)
    Qw = _add(Qw, as_lists(N1))
    Qu = _add(Qu, as_lists(N2))
    if scale is not None:
        Qw = _congruence(Qw, scale)
        Qu = _congruence(Qu, scale)
        Piw = _congruence(Piw, (scale[2], scale[3]))
    # rho never enters the unweighted part: its row must vanish (checked by the caller through
    # ``rho_row``) and the definiteness check is on (s, s^2, a).
    blocks = {"weighted": (Qw, "<=0"), "unweighted": ([row[:3] for row in Qu[:3]], "<=0"),
              "perp_weighted": (Piw, "<=0"), "perp_unweighted": (Piu, "<=0")}
    blocks["_rho_row"] = Qu[3]
    return blocks


def rho_free_basis(basis) -> list:
    """Indices of finite-time multipliers whose N2 does not touch the rho row."""
    return [i for i, (_, B2) in enumerate(basis) if all(B2[3, j] == 0 for j in range(B2.shape[0]))]
