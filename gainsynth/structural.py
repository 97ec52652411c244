"""Structural analysis of LMIs before solving (facial reduction).

For a constraint ``M(x) <= 0`` (or ``>= 0``) that is affine in the decision
variables ``x``: a diagonal entry that is *identically* zero forces its whole
row to be zero (a semidefinite matrix with a zero diagonal entry has that row
zero).  Each forced entry is a linear equation in ``x``; solving it and
substituting may create new identically-zero diagonal entries, so the
deduction is iterated to a fixpoint.  When a variable that must be strictly
positive (a diagonal entry of a ``> 0`` matrix) is forced to zero, the
constraints are infeasible, and the recorded chain of deductions is the proof.

Pivots are taken only on coefficients that are provably non-zero on the whole
parameter domain (numbers, and products of parameters declared positive), so
a proof found with symbolic parameters holds for every admissible value.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:      # SymPy is imported where it is used: loading a cached proof needs no SymPy
    import sympy as sp


@dataclass
class Constraint:
    """A symbolic LMI: ``matrix <= 0`` or ``>= 0``; ``strict`` asks ``< 0``/``> 0``."""

    name: str
    matrix: Any                      # a SymPy Matrix
    sense: str                       # "<=0" or ">=0"
    row_labels: Sequence[str]
    strict: bool = False


@dataclass
class Deduction:
    constraint: str
    row: str
    text: str


@dataclass
class StructuralResult:
    infeasible: bool
    steps: list[Deduction] = field(default_factory=list)
    substitutions: dict = field(default_factory=dict)
    contradiction: str = ""

    def proof_lines(self) -> list[str]:
        lines = [s.text for s in self.steps]
        if self.contradiction:
            lines.append(self.contradiction)
        return lines


def _safe_coefficient(c, positive: set) -> bool:
    """True if ``c`` is non-zero for every admissible parameter value."""
    import sympy as sp
    c = sp.factor(c)
    if c.is_number:
        return c != 0
    factors = sp.Mul.make_args(c)
    for f in factors:
        base, _exp = f.as_base_exp()
        if base.is_number:
            if base == 0:
                return False
            continue
        if base not in positive:
            return False
    return True


def facial_reduction(constraints: Sequence[Constraint], variables: Sequence[sp.Symbol],
                     positive: Sequence[sp.Symbol] = (), max_rounds: int = 50,
                     var_names: dict | None = None) -> StructuralResult:
    """Propagate forced zeros through ``constraints`` and look for a contradiction.

    Parameters
    ----------
    constraints : list of Constraint
    variables : decision variables (the LMI is affine in them).
    positive : parameters known to be > 0 (safe pivots).
    var_names : readable names of variables for the proof text.
    """
    import sympy as sp
    pos = set(positive)
    vset = set(variables)
    subs: dict = {}
    steps: list[Deduction] = []
    names = var_names or {}

    def show(expr) -> str:
        return str(sp.expand(expr).xreplace({v: sp.Symbol(names.get(v, str(v))) for v in vset}))

    for _ in range(max_rounds):
        changed = False
        for con in constraints:
            M = con.matrix.xreplace(subs) if subs else con.matrix
            n = M.shape[0]
            for j in range(n):
                if sp.expand(M[j, j]) != 0:
                    continue
                for i in range(n):
                    if i == j:
                        continue
                    e = sp.expand(M.xreplace(subs)[i, j]) if subs else sp.expand(M[i, j])
                    if e == 0:
                        continue
                    lin = [v for v in vset if e.has(v)]
                    if not lin:
                        return StructuralResult(True, steps, subs,
                                                f"{con.name}: row {con.row_labels[j]} must vanish, "
                                                f"but entry ({con.row_labels[i]}, {con.row_labels[j]}) "
                                                f"= {e} is a non-zero constant")
                    pivot = None
                    for v in sorted(lin, key=lambda s: str(s)):
                        c = sp.expand(e).coeff(v)
                        if _safe_coefficient(c, pos):
                            pivot = (v, c)
                            break
                    if pivot is None:
                        continue
                    v, c = pivot
                    sol = sp.expand(-(e - c * v) / c)
                    steps.append(Deduction(
                        con.name, con.row_labels[j],
                        f"{con.name} {con.sense.replace('<=0', '⪯ 0').replace('>=0', '⪰ 0')} has a zero "
                        f"diagonal entry at {con.row_labels[j]}, so its row vanishes: entry "
                        f"({con.row_labels[i]}, {con.row_labels[j]}) = {show(e)} = 0  ⇒  "
                        f"{names.get(v, str(v))} = {show(sol)}"))
                    subs = {w: sp.expand(val.xreplace({v: sol})) for w, val in subs.items()}
                    subs[v] = sol
                    M = con.matrix.xreplace(subs)
                    changed = True
        # strict requirements: diagonal entries of strict constraints must not vanish
        for con in constraints:
            if not con.strict:
                continue
            M = con.matrix.xreplace(subs)
            for j in range(M.shape[0]):
                if sp.expand(M[j, j]) == 0:
                    return StructuralResult(
                        True, steps, subs,
                        f"Hence the diagonal entry {con.row_labels[j]} of {con.name} is forced to 0, "
                        f"contradicting {con.name} {'≻' if con.sense == '>=0' else '≺'} 0: "
                        f"the conditions are infeasible.")
        if not changed:
            break
    return StructuralResult(False, steps, subs, "")
