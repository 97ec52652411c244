"""Proposition 1 of the paper as printed: its LMIs and the two proofs that they are infeasible.

The LMIs (62)-(66) in the descriptor variable rho = [chi; chi'; B_S xi_bar]:

    Psi1 = [[g P1 + P2 A1 + A1^T P2^T, P1 - P2 + A1^T P3^T, P2 + A1^T P4^T],
            [*, -P3 - P3^T, P3 - P4^T],
            [*, *, P4 + P4^T - b K_xi]]
    Psi_i = [[P2 A_i + A_i^T P2^T, A_i^T P3^T, A_i^T P4^T], [*, 0, 0], [*, *, 0]],  i = 2..5

over P1 = P1^T > 0 and free P2, P3, P4.  ("P2" in the (1,3) block of Psi1 is
printed as such in (62); kept verbatim.)

They are infeasible for every gain set and every gamma > 0 (two independent
proofs, both produced by the tool: the facial reduction of
:mod:`gainsynth.structural`, and an exact witness from the null vector of A1).

This module holds the mathematics only (no family, no solver): the builder
:func:`descriptor_lmi`, the symbolic system, the facial reduction and the exact witness.
The family (:mod:`gainsynth.families.prop1`) and the explanation
(:mod:`gainsynth.explain`) both build on it.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction
from collections.abc import Callable

import numpy as np
import sympy as sp

from gainsynth import symbolic
from gainsynth.gains import Gains
from gainsynth.structural import Constraint, StructuralResult, facial_reduction

#: Margin used for the strict requirement P1 > 0 in the numerical SDP.
P1_MARGIN = 1e-6
BLOCK_NAMES = ("χ", "χ̇", "w")   # rho = [chi; chi'; w = B_S xi_bar]


@dataclass(frozen=True)
class Prop1Data:
    """Numbers of Proposition 1 for one gain set."""

    gains: Gains
    gamma: float
    beta: float
    L_w: float

    @property
    def K_xi_scale(self) -> float:
        return 1.0 / self.L_w**2


def descriptor_lmi(A: list, gamma, beta, K, P1, P2, P3, P4, *, bmat: Callable = np.block,
                   zeros: Callable = lambda m: np.zeros((m, m))):
    """Psi1..Psi5 of (62)-(66) for any array type (float, Fraction objects, CVXPY).

    ``A`` holds A1..A5 (full 12x12 or reduced 4x4 patterns; P's of matching size);
    ``bmat`` assembles blocks and ``zeros(m)`` makes a zero block of the array type.
    Uses only +, -, * and @ so exact arithmetic stays exact.
    """
    A1 = A[0]
    m = A1.shape[0]
    Z = zeros(m)
    T = _transpose
    psi1 = bmat([
        [gamma * P1 + P2 @ A1 + T(A1) @ T(P2), P1 - P2 + T(A1) @ T(P3), P2 + T(A1) @ T(P4)],
        [T(P1 - P2 + T(A1) @ T(P3)), -P3 - T(P3), P3 - T(P4)],
        [T(P2 + T(A1) @ T(P4)), T(P3 - T(P4)), P4 + T(P4) - beta * K],
    ])
    out = [psi1]
    for Ai in A[1:]:
        X = P2 @ Ai + T(Ai) @ T(P2)
        B = T(Ai) @ T(P3)
        C = T(Ai) @ T(P4)
        out.append(bmat([[X, B, C], [T(B), Z, Z], [T(C), Z, Z]]))
    return out


def _transpose(M):
    return M.T


def kron_full(pattern: np.ndarray) -> np.ndarray:
    """a (x) I3 for float or object arrays."""
    pattern = np.asarray(pattern)
    return np.kron(pattern, np.eye(3, dtype=int)) if pattern.dtype == object else np.kron(pattern, np.eye(3))


def numeric_lmi(data: Prop1Data, P: dict, *, reduced: bool = True) -> list[np.ndarray]:
    """Psi1..Psi5 as float arrays at given P (4x4 reduced or 12x12 full)."""
    A, _B = symbolic.numeric_patterns(data.gains.as_tuple())
    if not reduced:
        A = [kron_full(a) for a in A]
    m = A[0].shape[0]
    K = np.eye(m) * data.K_xi_scale
    return descriptor_lmi(A, data.gamma, data.beta, K, P["P1"], P["P2"], P["P3"], P["P4"])


# ---- structural proof (gain-symbolic, computed once per process) ------------

def _row_labels(m=4):
    return [f"{b}{i + 1}" for b in BLOCK_NAMES for i in range(m)]


@functools.cache
def symbolic_system():
    """Symbolic Psi1..Psi5 (reduced), P1 > 0, variables and readable names."""
    dec = symbolic.paper_decomposition()
    g, b, Lw = sp.symbols("gamma beta L_w", positive=True)
    m = dec.m
    P1 = sp.Matrix(m, m, lambda i, j: sp.Symbol(f"p1_{min(i, j) + 1}{max(i, j) + 1}"))
    P2, P3, P4 = (sp.Matrix(m, m, lambda i, j, q=q: sp.Symbol(f"p{q}_{i + 1}{j + 1}")) for q in (2, 3, 4))
    psis = descriptor_lmi(list(dec.A), g, b, sp.eye(m) / Lw**2, P1, P2, P3, P4,
                          bmat=lambda rows: sp.Matrix(sp.BlockMatrix(rows)), zeros=sp.zeros)
    variables = sorted({s for M in (P1, P2, P3, P4) for s in M.free_symbols}, key=str)
    names = {}
    for q, M in zip((1, 2, 3, 4), (P1, P2, P3, P4)):
        for i in range(m):
            for j in range(m):
                names[M[i, j]] = f"P{q}[{i + 1},{j + 1}]"
    labels = _row_labels(m)
    cons = [Constraint(f"Ψ{i + 1}", M, "<=0", labels) for i, M in enumerate(psis)]
    cons.append(Constraint("P1", P1, ">=0", [f"{i + 1}" for i in range(m)], strict=True))
    params = (g, b, Lw) + tuple(dec.k)
    return cons, variables, names, params


@functools.cache
def structural_proof() -> StructuralResult:
    """Facial reduction of Proposition 1 for symbolic gains (k1, k3 > 0; k2, k4 >= 0)."""
    cons, variables, names, params = symbolic_system()
    g, b, Lw, k1, k2, k3, k4 = params
    # Only k1, k3 (and gamma, beta, L_w) are safe pivots: k2 = k4 = 0 is admissible.
    return facial_reduction(cons, variables, positive=[g, b, Lw, k1, k3], var_names=names)


# ---- exact witness -------------------------------------------------------------

@dataclass
class Witness:
    """Null vector v of A1 (exact) and the quadratic form it exposes."""

    v: list[Fraction]                    # per-axis 4-vector, A1 v = 0
    A1v_is_zero: bool
    form_identity_holds: bool            # rho^T Psi1 rho == gamma v^T P1 v identically
    vPv_expression: str

    def to_json(self) -> dict:
        return {"v": [str(x) for x in self.v], "v_float": [float(x) for x in self.v],
                "rho": "[v ⊗ e1; 0; 0] (36 entries; chi-part v on axis 1, chi' and B_S xi_bar parts zero)",
                "A1_v_exactly_zero": self.A1v_is_zero,
                "rhoT_Psi1_rho": "gamma * v^T P1 v", "identity_checked_exactly": self.form_identity_holds,
                "vT_P1_v": self.vPv_expression}


def null_vector(k) -> list[Fraction]:
    """An exact rational null vector of the scalar pattern of A1 for rational gains."""
    from gainsynth.verify import exact_nullspace
    A, _ = symbolic.exact_patterns(k)
    ns = exact_nullspace(A[0])
    if not ns:  # pragma: no cover - A1 always has a zero row
        raise ArithmeticError("A1 unexpectedly non-singular")
    v = ns[0]
    piv = next(x for x in v if x != 0)
    return [x / piv for x in v]


@functools.cache
def witness_identity() -> bool:
    """Check once, for symbolic v, gains and P: rho^T Psi1 rho = gamma v^T P1 v + 2 v^T P2 A1 v.

    rho = [v; 0; 0].  With A1 v = 0 (checked exactly per gain set) the form is
    gamma v^T P1 v, which is > 0 for every P1 > 0.
    """
    cons, variables, names, params = symbolic_system()
    g = params[0]
    dec = symbolic.paper_decomposition()
    vs = sp.Matrix(sp.symbols("v1:5"))
    rho = sp.Matrix.vstack(vs, sp.zeros(8, 1))
    psi1 = cons[0].matrix
    P1 = cons[-1].matrix
    P2 = sp.Matrix(4, 4, lambda i, j: sp.Symbol(f"p2_{i + 1}{j + 1}"))
    lhs = (rho.T * psi1 * rho)[0, 0]
    rhs = g * (vs.T * P1 * vs)[0, 0] + 2 * (vs.T * P2 * dec.A[0] * vs)[0, 0]
    return sp.expand(lhs - rhs) == 0


def witness(gains: Gains, gamma: float) -> Witness:
    """Exact witness that Psi1 <= 0 fails for every P1 > 0 (proof 1)."""
    kq = gains.as_fractions()
    v = null_vector(kq)
    A, _ = symbolic.exact_patterns(kq)
    A1v = [sum(A[0][i, j] * v[j] for j in range(4)) for i in range(4)]
    terms = []
    for i in range(4):
        for j in range(4):
            c = v[i] * v[j]
            if c != 0:
                terms.append(f"{c}*P1[{i + 1},{j + 1}]")
    return Witness(v, all(x == 0 for x in A1v), witness_identity(), " + ".join(terms))


def witness_value(w: Witness, P1: np.ndarray, gamma: float) -> float:
    """rho^T Psi1 rho = gamma v^T P1 v at a numerical P1 (reduced 4x4)."""
    v = np.array([float(x) for x in w.v])
    return float(gamma * v @ P1 @ v)



__all__ = ["P1_MARGIN", "BLOCK_NAMES", "Prop1Data", "descriptor_lmi", "kron_full", "numeric_lmi",
           "symbolic_system", "structural_proof", "Witness", "null_vector", "witness_identity", "witness",
           "witness_value"]
