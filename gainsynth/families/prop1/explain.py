"""Plain-text explanations with the user's numbers substituted."""
from __future__ import annotations

import sympy as sp

from gainsynth import symbolic
from gainsynth.gains import DisturbanceBound, Gains


def _mat(M) -> str:
    rows = [[str(x) for x in row] for row in M.tolist()]
    w = max(len(x) for r in rows for x in r)
    return "\n".join("    [ " + "  ".join(x.rjust(w) for x in r) + " ]" for r in rows)


def explain_prop1(gains: Gains, disturbance: DisturbanceBound, *, gamma: float = 1.0, beta: float = 1.0) -> str:
    from gainsynth.families.prop1.lmi import witness
    from gainsynth.families.prop1.symbolic import structural_proof

    dec = symbolic.paper_decomposition()
    kq = gains.as_fractions()
    sub = {s: sp.Rational(q.numerator, q.denominator) for s, q in zip(dec.k, kq)}
    w = witness(gains, gamma)
    proof = structural_proof()
    names = ["A1 (weight 1)", "A2 (weight 1/||S||^(1/2))", "A3 (weight 1/||S||)",
             "A4 (weight S S^T/||S||^(5/2))", "A5 (weight S S^T/||S||^3)"]
    out = [
        f"Proposition 1 for k = ({', '.join(str(q) for q in kq)}), gamma = {gamma:g}, beta = {beta:g}",
        "",
        "1. Closed loop (44):  S' = -k1 S/||S||^(1/2) - k2 S + Z + xi,   Z' = -k3 S/||S|| - k4 S",
        "   Coordinates (45):  chi = [S/||S||^(1/2); S/||S||; S; Z]  (every matrix below is a (x) I3).",
        "",
        "2. Decomposition (47), derived by SymPy; identity check chi'(true) - rhs(47) = "
        + ("0 (holds)." if symbolic.verify_identity(dec).is_zero_matrix else "NON-ZERO (does not hold!)"),
    ]
    for nm, a in zip(names, dec.A):
        out += [f"   {nm} =", _mat(a.subs(sub))]
    out += ["   B_S (columns xi, xi/n^(1/2), xi/n, SS^T xi/n^(5/2), SS^T xi/n^3) =", _mat(dec.B), ""]
    vs = ", ".join(str(x) for x in w.v)
    out += [
        "3. Proof 1 (singular A1).  The second block row of A1 is zero, so A1 is singular.",
        f"   v = ({vs}) satisfies A1 v = 0 exactly: {w.A1v_is_zero}.",
        "   With rho = [v; A1 v; 0] = [v; 0; 0]:  rho^T Psi1 rho = gamma v^T P1 v "
        f"(identity checked exactly: {w.form_identity_holds}),",
        f"   i.e. {gamma:g} * ({w.vPv_expression}),",
        "   which is > 0 for every P1 > 0.  Hence Psi1 <= 0 is impossible: Proposition 1 is infeasible.",
        "",
        "4. Proof 2 (facial reduction: a semidefinite matrix with a zero diagonal entry has that row zero).",
    ]
    out += [f"   {i + 1:2d}. {line}" for i, line in enumerate(proof.proof_lines())]
    out += [
        "",
        "5. What solvers do with it: SCS at default accuracy may report 'optimal' with lambda_min(P1)",
        "   at the size of the margin; the re-check above rejects any such point. gainsynth therefore",
        "   reports Proposition 1 as infeasible, and offers sound certificates (ellipsoid, finite-time).",
    ]
    return "\n".join(out)
