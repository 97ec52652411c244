"""The term algebra of the descriptor decomposition (47), in any coefficient ring (no SymPy).

Given a coordinate vector made of blocks ``S * n**p`` or ``Z * n**p`` (``n = ||S||``), chi' along
(44) is a sum of terms ``c * S n^p``, ``Z n^p``, ``xi n^p``, ``S S^T Z n^p``, ``S S^T xi n^p``
(product rule on ``S n^p``).  :func:`assemble` sorts them into the scalar patterns A1..A5 and B of

    chi' = A1 chi + n^(-1/2) A2 chi + n^(-1) A3 chi
           + A4 (S S^T / n^(5/2)) chi + A5 (S S^T / n^3) chi + B_S xi_bar   (47)

The coefficients are whatever the gains are: SymPy symbols (:mod:`gainsynth.symbolic`, which
also checks the identity independently), :class:`fractions.Fraction` (:func:`exact_patterns`,
the exact per-gain patterns the proofs use) or floats.  Exponents are always Fractions, so the
sorting is exact and the same for every ring.  This module imports no SymPy: the default
``certify`` path evaluates the patterns exactly without it.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
import functools
from fractions import Fraction

import numpy as np

__all__ = ["DecompositionError", "HALF", "PAPER_CHI", "PAPER_XI_BAR", "PAPER_WEIGHTS", "exponent",
           "assemble", "exact_patterns", "numeric_patterns"]

HALF = Fraction(1, 2)
#: The paper's chi (45): (vector, power of n) per block.
PAPER_CHI = (("S", -HALF), ("S", Fraction(-1)), ("S", Fraction(0)), ("Z", Fraction(0)))
#: The paper's xi_bar (46): (kind, power of n); kind "xi" is xi n^p, "SSxi" is S S^T xi n^p.
PAPER_XI_BAR = (("xi", Fraction(0)), ("xi", -HALF), ("xi", Fraction(-1)), ("SSxi", Fraction(-5, 2)),
                ("SSxi", Fraction(-3)))
#: Weights of (47) in order A1..A5: ("scalar", p) is n^p, ("SS", p) is S S^T n^p.
PAPER_WEIGHTS = (("scalar", Fraction(0)), ("scalar", -HALF), ("scalar", Fraction(-1)),
                 ("SS", Fraction(-5, 2)), ("SS", Fraction(-3)))


class DecompositionError(ValueError):
    """A term of chi' has no place in the chosen coordinates/weights."""


def exponent(p) -> Fraction:
    """A power of n as an exact Fraction (int, Fraction, SymPy Rational or a float like -0.5)."""
    if isinstance(p, (int, Fraction)):
        return Fraction(p)
    return Fraction(str(p))      # SymPy Rational prints as "-1/2"; a float as "-0.5"


# A term is (coeff, kind, p): kind in {"S", "Z", "xi", "SSZ", "SSxi"} meaning
# coeff * S n^p, Z n^p, xi n^p, S S^T Z n^p, S S^T xi n^p.

def _sdot_terms(k):
    k1, k2, _k3, _k4 = k
    return [(-k1, "S", -HALF), (-k2, "S", Fraction(0)), (1, "Z", Fraction(0)), (1, "xi", Fraction(0))]


def _zdot_terms(k):
    _k1, _k2, k3, k4 = k
    return [(-k3, "S", Fraction(-1)), (-k4, "S", Fraction(0))]


def _derivative_terms(vec: str, p: Fraction, k) -> list:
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


def _combine(terms, normalize: Callable) -> dict:
    acc: dict = {}
    for c, kind, p in terms:
        acc[(kind, p)] = normalize(acc.get((kind, p), 0) + c)
    return {key: c for key, c in acc.items() if c != 0}


def assemble(k: Sequence, chi=PAPER_CHI, xi_bar=PAPER_XI_BAR, weights=PAPER_WEIGHTS, *,
             normalize: Callable = lambda c: c) -> tuple[list[dict], dict]:
    """Sort the terms of chi' into the patterns of (47), in the coefficient ring of ``k``.

    Rules (deterministic, so the non-unique decomposition is canonical): ``S n^p`` terms go to
    the chi block ``S n^p`` with weight 1; ``Z n^p`` to the ``Z`` block with scalar weight
    ``n^p``; ``S S^T Z n^p`` to the ``Z`` block with weight ``S S^T n^p``; disturbance terms to
    the matching xi_bar entry.

    Parameters
    ----------
    k : sequence of 4 coefficients
        The gains k1..k4 (SymPy symbols, Fractions or floats).
    chi, xi_bar, weights : tuples of (kind, power of n)
        The coordinates (45), the disturbance vector (46) and the weights of (47).
    normalize : callable
        Applied to every accumulated coefficient (``sympy.expand`` for symbols).

    Returns
    -------
    A : list of dict
        One sparse pattern per weight, ``{(row, col): coefficient}``.
    B : dict
        ``{(row, col): coefficient}`` of B_S (columns follow ``xi_bar``).

    Raises
    ------
    DecompositionError
        A term has no chi block, weight or xi_bar entry.
    """
    chi = [(v, exponent(p)) for v, p in chi]
    idx_chi = {(v, p): i for i, (v, p) in enumerate(chi)}
    idx_w = {(w, exponent(p)): i for i, (w, p) in enumerate(weights)}
    idx_xi = {(kd, exponent(p)): i for i, (kd, p) in enumerate(xi_bar)}
    if ("Z", 0) not in idx_chi:
        raise DecompositionError("chi needs a Z block")
    z_col = idx_chi[("Z", 0)]
    A: list[dict] = [{} for _ in weights]
    B: dict = {}

    def add(target: dict, key: tuple, c) -> None:
        target[key] = normalize(target.get(key, 0) + c)

    for row, (vec, p) in enumerate(chi):
        for (kind, q), c in _combine(_derivative_terms(vec, p, k), normalize).items():
            if kind == "S":
                if ("S", q) not in idx_chi:
                    raise DecompositionError(f"term S n^{q} of d/dt chi[{row}] has no chi block")
                add(A[idx_w[("scalar", Fraction(0))]], (row, idx_chi[("S", q)]), c)
            elif kind in ("Z", "SSZ"):
                key = ("scalar", q) if kind == "Z" else ("SS", q)
                if key not in idx_w:
                    raise DecompositionError(f"term {kind} n^{q} of d/dt chi[{row}] has no weight")
                add(A[idx_w[key]], (row, z_col), c)
            else:
                if (kind, q) not in idx_xi:
                    raise DecompositionError(f"term {kind} n^{q} of d/dt chi[{row}] has no xi_bar entry")
                add(B, (row, idx_xi[(kind, q)]), c)
    return A, B


def _dense(entries: dict, shape: tuple, zero: Fraction) -> np.ndarray:
    out = np.empty(shape, dtype=object)
    out.fill(zero)
    for (i, j), c in entries.items():
        out[i, j] = Fraction(c)
    return out


def exact_patterns(k) -> tuple[list[np.ndarray], np.ndarray]:
    """Patterns A1..A5 and B_S of the paper's chi as object arrays of Fractions.

    Parameters
    ----------
    k : sequence of 4 numbers
        Gains, converted exactly with ``Fraction(x)`` (a float is its exact binary value).

    Returns
    -------
    A : list of 5 ndarray (4 x 4, dtype object)
    B : ndarray (4 x 5, dtype object)
    """
    return _exact_patterns(tuple(Fraction(x) for x in k))


@functools.lru_cache(maxsize=32)
def _exact_patterns(kq: tuple) -> tuple[list[np.ndarray], np.ndarray]:
    """:func:`exact_patterns` for exact gains, memoised (a certify asks for the same gains several
    times); the arrays are read-only so that no caller can change what the next one gets."""
    A, B = assemble(list(kq))
    m = len(PAPER_CHI)
    out = [_dense(a, (m, m), Fraction(0)) for a in A], _dense(B, (m, len(PAPER_XI_BAR)), Fraction(0))
    for arr in (*out[0], out[1]):
        arr.setflags(write=False)
    return list(out[0]), out[1]


def numeric_patterns(k) -> tuple[list[np.ndarray], np.ndarray]:
    """Float patterns (A1..A5, B_S) of the paper's chi: the exact patterns, rounded once."""
    A, B = exact_patterns(k)
    return [a.astype(float) for a in A], B.astype(float)
