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

import sympy as sp

from gainsynth import patterns
from gainsynth.closed_loop import symbolic_rhs, symbols

HALF = sp.Rational(1, 2)
DecompositionError = patterns.DecompositionError

#: The paper's chi (45): (vector, power of n) per block.
PAPER_CHI = (("S", -HALF), ("S", -1), ("S", 0), ("Z", 0))
#: The paper's xi_bar (46): (kind, power of n); kind "xi" is xi n^p, "SSxi" is S S^T xi n^p.
PAPER_XI_BAR = (("xi", 0), ("xi", -HALF), ("xi", -1), ("SSxi", -sp.Rational(5, 2)), ("SSxi", -3))
#: Weights of (47) in order A1..A5: ("scalar", p) is n^p, ("SS", p) is S S^T n^p.
PAPER_WEIGHTS = (("scalar", 0), ("scalar", -HALF), ("scalar", -1),
                 ("SS", -sp.Rational(5, 2)), ("SS", -3))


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


def decompose(chi=PAPER_CHI, xi_bar=PAPER_XI_BAR, weights=PAPER_WEIGHTS) -> Decomposition:
    """Derive the patterns A_w and B of (47) for the coordinates ``chi``, for symbolic gains.

    The term algebra is :func:`gainsynth.patterns.assemble` (the same code that evaluates the
    patterns exactly for numeric gains) run on SymPy symbols, then simplified.  Rules
    (deterministic, so the non-unique decomposition is canonical): ``S n^p`` terms go to the
    chi block ``S n^p`` with weight 1; ``Z n^p`` to the ``Z`` block with scalar weight ``n^p``;
    ``S S^T Z n^p`` to the ``Z`` block with weight ``S S^T n^p``; disturbance terms to the
    matching xi_bar entry.  Anything else raises :class:`DecompositionError`.
    """
    _, _, _, k = symbols()
    m = len(chi)
    sparse_A, sparse_B = patterns.assemble(k, chi, xi_bar, weights, normalize=sp.expand)
    A = [sp.zeros(m, m) for _ in weights]
    B = sp.zeros(m, len(xi_bar))
    for a, entries in zip(A, sparse_A):
        for (i, j), c in entries.items():
            a[i, j] = c
    for (i, j), c in sparse_B.items():
        B[i, j] = c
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


# ---- the decomposition for the paper's chi ---------------------------------------

@functools.cache
def paper_decomposition() -> Decomposition:
    """The decomposition for the paper's chi (SymPy runs once per process)."""
    return decompose()


#: Exact and float patterns for numeric gains (no SymPy; see :mod:`gainsynth.patterns`).
exact_patterns = patterns.exact_patterns
numeric_patterns = patterns.numeric_patterns
