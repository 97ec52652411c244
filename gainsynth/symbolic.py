"""Symbolic descriptor decomposition of the closed loop (44) (SymPy).

Given a coordinate vector made of blocks ``S * n**p`` or ``Z * n**p``
(``n = ||S||``), the paper's choice being

    chi = [S/n^(1/2); S/n; S; Z]                                   (45)

this module differentiates chi along (44) term by term (product rule on
``S n^p``), and sorts every term by its scalar weight into

    chi' = A1 chi + n^(-1/2) A2 chi + n^(-1) A3 chi
           + A4 (S S^T / n^(5/2)) chi + A5 (S S^T / n^3) chi + B_S xi_bar   (47)

with xi_bar = [xi; xi/n^(1/2); xi/n; S S^T xi/n^(5/2); S S^T xi/n^3]  (46).

Every matrix is ``a (x) I3`` for a small scalar pattern ``a``; the patterns are
the output (:class:`Decomposition`).  The identity is then checked by an
*independent* computation: chi' from SymPy's Jacobian of chi times the vector
field, minus the rebuilt right-hand side, must simplify to 0
(:func:`verify_identity`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sympy as sp

from gainsynth.closed_loop import symbolic_rhs, symbols

HALF = sp.Rational(1, 2)

#: The paper's chi (45): (vector, power of n) per block.
PAPER_CHI = (("S", -HALF), ("S", -1), ("S", 0), ("Z", 0))
#: The paper's xi_bar (46): (kind, power of n); kind "xi" is xi n^p, "SSxi" is S S^T xi n^p.
PAPER_XI_BAR = (("xi", 0), ("xi", -HALF), ("xi", -1), ("SSxi", -sp.Rational(5, 2)), ("SSxi", -3))
#: Weights of (47) in order A1..A5: ("scalar", p) is n^p, ("SS", p) is S S^T n^p.
PAPER_WEIGHTS = (("scalar", 0), ("scalar", -HALF), ("scalar", -1),
                 ("SS", -sp.Rational(5, 2)), ("SS", -3))


class DecompositionError(ValueError):
    """A term of chi' has no place in the chosen coordinates/weights."""


@dataclass(frozen=True)
class Decomposition:
    """Scalar patterns of (47): ``A[w]`` (m x m) per weight and ``B`` (m x len(xi_bar)).

    Entries are SymPy expressions in the gains ``k = (k1, k2, k3, k4)``.
    """

    chi: tuple
    xi_bar: tuple
    weights: tuple
    A: tuple            # tuple of sympy Matrices, one per weight
    B: sp.Matrix
    k: tuple

    @property
    def m(self) -> int:
        return len(self.chi)


# ---- term algebra -----------------------------------------------------------
# A term is (coeff, kind, p): kind in {"S", "Z", "xi", "SSZ", "SSxi"} meaning
# coeff * S n^p, Z n^p, xi n^p, S S^T Z n^p, S S^T xi n^p.

def _sdot_terms(k):
    k1, k2, k3, k4 = k
    return [(-k1, "S", -HALF), (-k2, "S", 0), (sp.Integer(1), "Z", 0), (sp.Integer(1), "xi", 0)]


def _zdot_terms(k):
    k1, k2, k3, k4 = k
    return [(-k3, "S", -1), (-k4, "S", 0)]


def _derivative_terms(vec: str, p, k):
    """d/dt (vec * n^p) along (44) as a list of terms (product rule)."""
    if vec == "Z":
        if p != 0:
            raise DecompositionError("only Z n^0 is supported as a Z block")
        return list(_zdot_terms(k))
    # d/dt (S n^p) = S' n^p + p S n^(p-2) (S^T S')
    out = []
    for c, kind, q in _sdot_terms(k):
        out.append((c, kind, q + p))
        # S n^(p-2) S^T (kind n^q)
        if kind == "S":          # S^T S = n^2
            out.append((p * c, "S", q + p))
        elif kind == "Z":
            out.append((p * c, "SSZ", q + p - 2))
        elif kind == "xi":
            out.append((p * c, "SSxi", q + p - 2))
    return out


def _combine(terms):
    acc: dict = {}
    for c, kind, p in terms:
        acc[(kind, p)] = sp.expand(acc.get((kind, p), 0) + c)
    return {key: c for key, c in acc.items() if c != 0}


def decompose(chi=PAPER_CHI, xi_bar=PAPER_XI_BAR, weights=PAPER_WEIGHTS) -> Decomposition:
    """Derive the patterns A_w and B of (47) for the coordinates ``chi``.

    Rules (deterministic, so the non-unique decomposition is canonical):
    ``S n^p`` terms go to the chi block ``S n^p`` with weight 1; ``Z n^p`` to
    the ``Z`` block with scalar weight ``n^p``; ``S S^T Z n^p`` to the ``Z``
    block with weight ``S S^T n^p``; disturbance terms to the matching
    xi_bar entry.  Anything else raises :class:`DecompositionError`.
    """
    _, _, _, k = symbols()
    m = len(chi)
    A = [sp.zeros(m, m) for _ in weights]
    B = sp.zeros(m, len(xi_bar))
    idx_chi = {(v, sp.nsimplify(p)): i for i, (v, p) in enumerate(chi)}
    idx_w = {(w, sp.nsimplify(p)): i for i, (w, p) in enumerate(weights)}
    idx_xi = {(kd, sp.nsimplify(p)): i for i, (kd, p) in enumerate(xi_bar)}
    try:
        z_col = idx_chi[("Z", 0)]
    except KeyError:
        raise DecompositionError("chi needs a Z block") from None
    for row, (vec, p) in enumerate(chi):
        for (kind, q), c in _combine(_derivative_terms(vec, sp.nsimplify(p), k)).items():
            if kind == "S":
                if ("S", q) not in idx_chi:
                    raise DecompositionError(f"term S n^{q} of d/dt chi[{row}] has no chi block")
                A[idx_w[("scalar", 0)]][row, idx_chi[("S", q)]] += c
            elif kind in ("Z", "SSZ"):
                key = ("scalar", q) if kind == "Z" else ("SS", q)
                if key not in idx_w:
                    raise DecompositionError(f"term {kind} n^{q} of d/dt chi[{row}] has no weight")
                A[idx_w[key]][row, z_col] += c
            else:
                if (kind, q) not in idx_xi:
                    raise DecompositionError(f"term {kind} n^{q} of d/dt chi[{row}] has no xi_bar entry")
                B[row, idx_xi[(kind, q)]] += c
    return Decomposition(tuple(chi), tuple(xi_bar), tuple(weights),
                         tuple(sp.simplify(a) for a in A), sp.simplify(B), tuple(k))


# ---- independent check -------------------------------------------------------

def _block_vectors(spec, S, Z, xi, n):
    out = []
    for kind, p in spec:
        if kind == "S":
            out.append(S * n**p)
        elif kind == "Z":
            out.append(Z * n**p)
        elif kind == "xi":
            out.append(xi * n**p)
        elif kind == "SSxi":
            out.append(S * (S.T * xi)[0, 0] * n**p)
        else:  # pragma: no cover
            raise DecompositionError(kind)
    return sp.Matrix.vstack(*out)


def verify_identity(dec: Decomposition) -> sp.Matrix:
    """Return chi'(true) - (rebuilt rhs of (47)), simplified; the zero matrix if it holds.

    chi'(true) is SymPy's Jacobian of chi(S, Z) times the vector field (44):
    an independent computation from the term algebra used by :func:`decompose`.
    """
    S, Z, xi, k = symbols()
    sub = dict(zip(dec.k, k))
    n = sp.sqrt((S.T * S)[0, 0])
    chi = _block_vectors(dec.chi, S, Z, xi, n)
    dS, dZ = symbolic_rhs(S, Z, xi, k)
    state = sp.Matrix.vstack(S, Z)
    chidot = chi.jacobian(state) * sp.Matrix.vstack(dS, dZ)
    xib = _block_vectors(dec.xi_bar, S, Z, xi, n)
    I3 = sp.eye(3)
    rhs = sp.zeros(chi.shape[0], 1)
    SS = S * S.T
    for a, (w, p) in zip(dec.A, dec.weights):
        full = sp.kronecker_product(a.subs(sub), I3)
        W = n**p * (SS if w == "SS" else sp.Integer(1))
        if w == "SS":
            W = sp.kronecker_product(sp.eye(dec.m), SS * n**p)
        rhs += full * (W * chi)
    rhs += sp.kronecker_product(dec.B.subs(sub), I3) * xib
    diff = chidot - rhs
    # Evaluate with n as a positive symbol: substitute s3^2 = n^2 - s1^2 - s2^2 would
    # be heavier; simplify handles sqrt(s.s) directly.
    return sp.simplify(diff)


# ---- numeric patterns, cached ---------------------------------------------------

@functools.cache
def paper_decomposition() -> Decomposition:
    """The decomposition for the paper's chi (SymPy runs once per process)."""
    return decompose()


@functools.cache
def _lambdified():
    dec = paper_decomposition()
    fA = [sp.lambdify(dec.k, a, "numpy") for a in dec.A]
    fB = sp.lambdify(dec.k, dec.B, "numpy")
    return fA, fB


def numeric_patterns(k) -> tuple[list[np.ndarray], np.ndarray]:
    """Float patterns (A1..A5, B_S) of the paper's chi for gains ``k``."""
    fA, fB = _lambdified()
    return [np.array(f(*k), dtype=float) for f in fA], np.array(fB(*k), dtype=float)


@functools.cache
def _polynomial_tables():
    """Each pattern entry as [(Fraction coeff, exponents of k1..k4)] for fast exact evaluation."""
    from fractions import Fraction
    dec = paper_decomposition()

    def table(M):
        out = []
        for i in range(M.shape[0]):
            row = []
            for j in range(M.shape[1]):
                poly = sp.Poly(M[i, j], *dec.k)
                row.append([(Fraction(int(sp.Rational(c).p), int(sp.Rational(c).q)), mon)
                            for mon, c in poly.terms()])
            out.append(row)
        return out
    return [table(a) for a in dec.A], table(dec.B)


def exact_patterns(k) -> tuple[list[np.ndarray], np.ndarray]:
    """The same patterns as object arrays of Fractions for rational gains ``k``."""
    from fractions import Fraction
    kq = [Fraction(x) for x in k]
    tA, tB = _polynomial_tables()

    def ev(table):
        out = np.empty((len(table), len(table[0])), dtype=object)
        for i, row in enumerate(table):
            for j, terms in enumerate(row):
                acc = Fraction(0)
                for c, mon in terms:
                    t = c
                    for x, e in zip(kq, mon):
                        if e:
                            t *= x**e
                    acc += t
                out[i, j] = acc
        return out
    return [ev(t) for t in tA], ev(tB)
