"""Proposition 1 of the paper, exactly as printed, and the truth about it.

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
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable

import numpy as np
import sympy as sp

from gainsynth import symbolic
from gainsynth.families.base import MethodResult, Verdict
from gainsynth.gains import Disturbance, Gains, decimal_fraction, positive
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


@functools.lru_cache(maxsize=None)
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


@functools.lru_cache(maxsize=None)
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


@functools.lru_cache(maxsize=None)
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


# ---- the family --------------------------------------------------------------

class Prop1Family:
    """The paper's Proposition 1, checked truthfully."""

    name = "prop1"

    def certify(self, gains: Gains, disturbance: Disturbance, *, gamma: float = 1.0,
                beta: float = 1.0, L_w: float | None = None, solver: str | None = None,
                reduced: bool = True, **_: Any) -> MethodResult:
        gamma = positive("gamma", gamma)
        beta = positive("beta", beta)
        L_w = positive("L_w", disturbance.L if L_w is None else L_w)
        data = Prop1Data(gains, gamma, beta, L_w)
        proof = structural_proof()
        wit = witness(gains, gamma)
        evidence: dict = {
            "gamma": gamma, "beta": beta, "K_xi": f"I/L_w^2 with L_w = {L_w:g}",
            "witness": wit.to_json(),
            "structural_proof": proof.proof_lines(),
            "structural_infeasible": proof.infeasible,
        }
        if solver:
            evidence["solver_run"] = solve_prop1(data, solver=solver, reduced=reduced, witness=wit)
        sound = wit.A1v_is_zero and wit.form_identity_holds
        if sound or proof.infeasible:
            parts = []
            if sound:
                parts.append("A1 is singular (its second block row is zero), so for v = ({}) with "
                             "A1 v = 0 and rho = [v; 0; 0], rho^T Psi1 rho = gamma v^T P1 v > 0 for "
                             "every P1 > 0, i.e. Psi1 <= 0 fails (checked exactly)"
                             .format(", ".join(str(x) for x in wit.v)))
            if proof.infeasible:
                parts.append("the zero diagonal blocks of Psi2..Psi5 force a diagonal entry of P1 "
                             "to 0 (facial reduction, see `gainsynth explain prop1`)")
            reason = ("Proposition 1 is infeasible for every gain set: "
                      + "; independently, ".join(parts) + ".")
            return MethodResult(self.name, Verdict.INFEASIBLE, reason, evidence)
        return MethodResult(self.name, Verdict.UNKNOWN,  # pragma: no cover - proofs are general
                            "the infeasibility proof did not check for these gains", evidence)

    def certificate_data(self, result: MethodResult, gains: Gains, disturbance: Disturbance) -> dict | None:
        """Exact data of the infeasibility certificate: the null vector v of A1 and gamma."""
        if result.verdict is not Verdict.INFEASIBLE:
            return None
        return {"kind": "prop1-infeasibility", "v": result.evidence["witness"]["v"],
                "gamma": str(decimal_fraction(result.evidence["gamma"]))}

    def verify_data(self, data: dict, gains: Gains, disturbance: Disturbance, claimed=None) -> tuple[bool, str]:
        """Re-check exactly: v != 0, A1 v = 0, gamma > 0 (then rho^T Psi1 rho = gamma v^T P1 v > 0)."""
        try:
            v = [Fraction(x) for x in data["v"]]
            gamma = Fraction(data["gamma"])
        except (KeyError, ValueError, TypeError, ZeroDivisionError) as exc:
            return False, f"malformed prop1 data ({exc})"
        if len(v) != 4 or all(x == 0 for x in v):
            return False, "v must be a non-zero 4-vector"
        if gamma <= 0:
            return False, "gamma must be > 0"
        A, _ = symbolic.exact_patterns(gains.as_fractions())
        r = [sum(A[0][i, j] * v[j] for j in range(4)) for i in range(4)]
        if any(x != 0 for x in r):
            return False, f"A1 v != 0 (residual {[str(x) for x in r]}): not a witness"
        if not witness_identity():
            return False, "the symbolic identity rho^T Psi1 rho = gamma v^T P1 v + 2 v^T P2 A1 v failed"
        return True, "A1 v = 0 exactly with v != 0: rho^T Psi1 rho = gamma v^T P1 v > 0 for every P1 > 0"

    def explain(self, gains: Gains, disturbance: Disturbance, *, gamma: float = 1.0,
                beta: float = 1.0, **_: Any) -> str:
        from gainsynth.explain import explain_prop1
        return explain_prop1(gains, disturbance, gamma=gamma, beta=beta)


# ---- numerical SDP (what a solver says, and why it is not believed) -------------

def solve_prop1(data: Prop1Data, *, solver: str = "CLARABEL", reduced: bool = True,
                witness: Witness | None = None, **solver_overrides) -> dict:
    """Pose Proposition 1 to a solver, then re-check its answer independently.

    Returns a JSON-ready dict: the solver's status, what it returned, and the
    independent verdict on that answer (never ``certified``: the re-check of
    the proof's witness rejects every P1 > 0).
    """
    import cvxpy as cp

    from gainsynth.solve import SolveStatus, solve
    from gainsynth.verify import float_check

    A, _ = symbolic.numeric_patterns(data.gains.as_tuple())
    if not reduced:
        A = [kron_full(a) for a in A]
    m = A[0].shape[0]
    P1 = cp.Variable((m, m), symmetric=True)
    P2, P3, P4 = (cp.Variable((m, m)) for _ in range(3))
    psis = descriptor_lmi(A, data.gamma, data.beta, np.eye(m) * data.K_xi_scale, P1, P2, P3, P4,
                          bmat=cp.bmat, zeros=lambda k: np.zeros((k, k)))
    cons = [P1 >> P1_MARGIN * np.eye(m)]
    cons += [(M + M.T) / 2 << 0 for M in psis]
    prob = cp.Problem(cp.Minimize(0), cons)
    out = solve(prob, solver, **solver_overrides)
    rec: dict = {"solver": out.to_json(), "reduced": reduced, "P1_margin": P1_MARGIN}
    if out.status is SolveStatus.SOLVED and P1.value is not None:
        vals = {"P1": P1.value, "P2": P2.value, "P3": P3.value, "P4": P4.value}
        blocks = {f"Psi{i + 1}": (M, "<=0") for i, M in enumerate(numeric_lmi(data, vals, reduced=reduced))}
        blocks["P1"] = (vals["P1"], ">=0")
        fc = float_check(blocks)
        rec["lambda_min_P1"] = float(np.linalg.eigvalsh((vals["P1"] + vals["P1"].T) / 2).min())
        rec["float_check"] = fc.to_json()
        if witness is not None:
            P1r = vals["P1"] if reduced else vals["P1"][::3, ::3]
            rec["witness_value"] = witness_value(witness, (P1r + P1r.T) / 2, data.gamma)
        rec["accepted"] = False
        rec["why_rejected"] = ("the solver's point fails the independent re-check: "
                               + ("; ".join(fc.failures()) or "P1 is at the margin")
                               + (f"; rho^T Psi1 rho = {rec.get('witness_value', float('nan')):.3e} > 0"
                                  if witness is not None else ""))
    else:
        rec["accepted"] = False
        rec["why_rejected"] = f"solver status {out.raw_status}: no certificate"
    return rec
