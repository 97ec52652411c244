"""The ``finite-time`` family: exact convergence S -> 0 for a Lipschitz disturbance.

With W = Z + xi and ||xi_dot|| <= L_dot the loop reads

    S' = -k1 S/||S||^(1/2) - k2 S + W,    W' = -k3 S/||S|| - k4 S + xi_dot.

* Necessary condition (proved in docs/theory.md (Part II), 'Finite time: necessity'):
  if S(t) = 0 on [T, oo) then ||xi_dot|| <= k3 a.e. on [T, oo).  Hence for
  k3 < L_dot the admissible disturbance xi(t) = A sin(L_dot t / A) e (any A > 0)
  defeats finite-time convergence: verdict ``infeasible`` with that reason.
* Sufficient condition (Moreno-Osorio-type, vector/radial form): an LMI in
  x = (s, s^2, a, rho_r), rho = ||S||^(1/2) xi_dot, with zero-identity
  multipliers and an S-procedure on ||rho||^2 <= L_dot^2 s^2, giving
  V' <= -eps ||S||^(-1/2) ||zeta||^2 <= -eps V^(1/2)/lambda_max(P)^(1/2), so
  T <= 2 sqrt(lambda_max V(0)) / eps.  Verified in float and exactly.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from gainsynth.families.base import MethodResult, Recheck, Verdict, build_options
from gainsynth.families.ellipsoid_core import (X_EXPS_FINITE_TIME, combine, finite_time_blocks,
                                              multiplier_basis, multiplier_residual, rho_free_basis,
                                              to_array)
from gainsynth.gains import Disturbance, Gains, initial_state
from gainsynth import verify as V

EXACT_MARGIN = Fraction(1, 10**12)
FLOAT_REL_MARGIN = 1e-10
MAX_DEN = 10**12


def necessary_condition(gains: Gains, L_dot: float) -> dict:
    """k3 >= L_dot is necessary for finite-time convergence under ||xi_dot|| <= L_dot."""
    ok = gains.k3 >= L_dot
    return {"holds": ok, "k3": gains.k3, "L_dot": L_dot,
            "statement": "if S = 0 on [T, oo) then Z = -xi there and ||Z'|| <= k3, so ||xi_dot|| <= k3 a.e.",
            "witness": None if ok else {"xi": "A sin(L_dot t / A) e, any unit e, amplitude A <= L",
                                        "why": "||xi_dot|| = L_dot |cos(.)| > k3 on a set of positive "
                                               "measure in every interval"}}


class _FTSDP:
    def __init__(self):
        import cvxpy as cp
        basis = multiplier_basis(X_EXPS_FINITE_TIME)
        self.basis = basis
        P = cp.Variable((3, 3), symmetric=True)
        c = cp.Variable(len(basis))
        tau = cp.Variable()
        eps = cp.Variable()
        k = [cp.Parameter(nonneg=True) for _ in range(4)]
        ld2 = cp.Parameter(nonneg=True)
        Pl = [[P[i, j] for j in range(3)] for i in range(3)]
        cl = [c[i] for i in range(len(basis))]
        bl = finite_time_blocks(k, ld2, Pl, tau, eps, combine(basis, cl, 0), combine(basis, cl, 1))
        bl.pop("_rho_row")
        keep = set(rho_free_basis(basis))
        cons = [c[i] == 0 for i in range(len(basis)) if i not in keep]
        m = 1e-6
        for name, (M, _) in bl.items():
            E = cp.bmat([[cp.reshape(e if isinstance(e, cp.Expression) else cp.Constant(float(e)),
                                     (1, 1), order="C") for e in row] for row in M])
            cons.append(-(E + E.T) / 2 - m * np.eye(len(M)) >> 0)
        cons += [P >> m * np.eye(3), P << np.eye(3), tau >= 0, eps <= 10, cp.abs(c) <= 1e4, tau <= 1e4]
        self.problem = cp.Problem(cp.Maximize(eps), cons)
        self.v = dict(P=P, c=c, tau=tau, eps=eps)
        self.k, self.ld2 = k, ld2


_SDP = None


def _sdp():
    global _SDP
    if _SDP is None:
        _SDP = _FTSDP()
    return _SDP


def verify_finite_time(ex: dict) -> dict:
    basis_res = multiplier_residual(ex["N1"], ex["N2"], X_EXPS_FINITE_TIME)
    ident = all(Fraction(v) == 0 for v in basis_res.values())
    bq = finite_time_blocks(ex["k"], ex["Ldot2"], ex["P"], ex["tau"], ex["eps"], ex["N1"], ex["N2"])
    rho_row_zero = all(Fraction(v) == 0 for v in bq.pop("_rho_row"))
    ident = ident and rho_row_zero
    bq = {n: (to_array(M), s) for n, (M, s) in bq.items()}
    bq["P"] = (to_array(ex["P"]), ">=0")
    bf = {n: (np.array(M, dtype=float), s) for n, (M, s) in bq.items()}
    fc = V.float_check(bf, FLOAT_REL_MARGIN)
    xc = V.exact_check(bq, EXACT_MARGIN)
    ok = fc.passed and xc.passed and ident and ex["tau"] >= 0 and ex["eps"] > 0
    return {"passed": ok, "float": fc, "exact": xc, "identity": ident,
            "failures": fc.failures() + xc.failures}


@dataclass(frozen=True)
class FiniteTimeOptions:
    """Options of the ``finite-time`` method.

    Parameters
    ----------
    x0 : sequence of 6 floats, optional
        Initial state (S1, S2, S3, Z1, Z2, Z3): the certified bound on the convergence time
        from that state is reported as ``T_bound``.
    """

    x0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", initial_state("finite-time option x0", self.x0))


class FiniteTimeFamily:
    """Finite-time convergence to S = 0 under ||xi_dot|| <= L_dot."""

    name: ClassVar[str] = "finite-time"
    Options: ClassVar[type] = FiniteTimeOptions

    def certify(self, gains: Gains, disturbance: Disturbance, options: Any = None) -> MethodResult:
        """Finite-time verdict: the necessary condition k3 >= L_dot, then the LMI certificate.

        Parameters
        ----------
        gains : Gains
        disturbance : Disturbance
            Needs ``L_dot``; without it the verdict is ``unknown``.
        options : FiniteTimeOptions or mapping, optional

        Returns
        -------
        MethodResult
            ``infeasible`` with the necessary condition's proof when k3 < L_dot, ``certified``
            only after the exact re-check of the LMI certificate, otherwise ``unknown``.
        """
        opts = build_options(FiniteTimeOptions, self.name, options)
        x0 = opts.x0
        solver = "CLARABEL"
        t0 = time.perf_counter()
        if disturbance.L_dot is None:
            return MethodResult(self.name, Verdict.UNKNOWN,
                                "No bound on ||xi_dot|| given: finite-time convergence cannot be assessed.",
                                {"verdict": "unknown", "reason": "L_dot missing"})
        Ld = disturbance.L_dot
        nec = necessary_condition(gains, Ld)
        if not nec["holds"]:
            reason = (f"Practically stable at best, not finitely convergent, for this disturbance: "
                      f"k3 = {gains.k3:g} < L_dot = {Ld:.4g}. Staying on S = 0 forces Z = -xi and "
                      f"||Z'|| <= k3, so any xi with ||xi_dot|| > k3 on a set of positive measure "
                      f"(e.g. the sinusoid A sin(L_dot t/A)) keeps S from converging in finite time.")
            return MethodResult(self.name, Verdict.INFEASIBLE, reason,
                                {"verdict": "infeasible", "reason": reason,
                                 "necessary_condition": nec, "seconds": time.perf_counter() - t0})
        from gainsynth.solve import SolveStatus, solve
        sdp = _sdp()
        for p, v in zip(sdp.k, gains.as_tuple()):
            p.value = float(v)
        sdp.ld2.value = float(Ld) ** 2
        out = solve(sdp.problem, solver)
        if out.status is not SolveStatus.SOLVED:
            why = f"solver status {out.raw_status} (k3 >= L_dot holds, but the LMI gave no certificate)"
            return MethodResult(self.name, Verdict.UNKNOWN, f"Not certified: {why}.",
                                {"verdict": "unknown", "reason": why, "solver": out.to_json()})
        ex = self._exact(gains, Ld, sdp)
        rep = verify_finite_time(ex)
        if not rep["passed"]:
            why = "solved point failed the independent re-check: " + "; ".join(rep["failures"][:3])
            return MethodResult(self.name, Verdict.UNKNOWN, f"Not certified: {why}.",
                                {"verdict": "unknown", "reason": why, "solver": out.to_json()})
        P = np.array([[float(v) for v in r] for r in ex["P"]])
        eps = float(ex["eps"])
        lmax = float(np.linalg.eigvalsh(P).max())
        ev = {"verdict": "certified", "P": P.tolist(), "eps": eps, "tau": float(ex["tau"]),
              "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": True,
                               "exact_margin": str(EXACT_MARGIN)},
              "T_bound_per_unit_zeta0": 2 * math.sqrt(lmax) / eps,
              "seconds": time.perf_counter() - t0}
        if x0 is not None:
            S0, Z0 = np.asarray(x0[:3]), np.asarray(x0[3:])
            r = float(np.linalg.norm(S0))
            zeta2 = r + r * r + (float(np.linalg.norm(Z0)) + disturbance.L) ** 2
            ev["T_bound"] = 2 * math.sqrt(lmax * zeta2) / eps
        reason = ("Certified: S and S' reach 0 in finite time for every ||xi_dot|| <= "
                  f"{Ld:.4g}; T <= 2 sqrt(lambda_max(P) V0)/eps with eps = {eps:.3g}.")
        ev["reason"] = reason
        return MethodResult(self.name, Verdict.CERTIFIED, reason, ev, ex)

    @staticmethod
    def _exact(gains, Ld, sdp) -> dict:
        v = sdp.v
        Pq = V.to_fraction((v["P"].value + v["P"].value.T) / 2, MAX_DEN)
        P = [[Pq[i, j] for j in range(3)] for i in range(3)]
        keep = set(rho_free_basis(sdp.basis))
        c = [Fraction(float(x)).limit_denominator(MAX_DEN) if i in keep else Fraction(0)
             for i, x in enumerate(v["c"].value)]
        tau = max(Fraction(0), Fraction(float(v["tau"].value)).limit_denominator(MAX_DEN))
        eps = Fraction(float(v["eps"].value)).limit_denominator(MAX_DEN)
        b = sdp.basis
        Ldq = Fraction(Ld) * (1 + Fraction(1, 2**40))
        return {"k": gains.as_fractions(), "Ldot2": Ldq * Ldq, "P": P, "tau": tau, "eps": eps,
                "N1": combine(b, c, 0), "N2": combine(b, c, 1)}

    # ---- certificate files (gainsynth.certfile) ----------------------------------------
    def certificate_data(self, result: MethodResult, gains: Gains, disturbance: Disturbance) -> dict | None:
        """Exact data re-checkable without a solver (infeasibility reason or the LMI certificate)."""
        if result.verdict is Verdict.INFEASIBLE:
            return {"kind": "finite-time-necessary-condition",
                    "statement": "k3 < L_dot: S = 0 on [T, oo) would need ||xi_dot|| <= k3 a.e.",
                    "k3": str(gains.as_fractions()[2]), "L_dot": str(Fraction(disturbance.L_dot))}
        if result.verdict is Verdict.CERTIFIED and isinstance(result.certificate, dict):
            ex = result.certificate
            q = lambda v: str(Fraction(v))  # noqa: E731
            return {"kind": "finite-time-lmi", "k": [q(v) for v in ex["k"]], "Ldot2": q(ex["Ldot2"]),
                    "P": [[q(v) for v in r] for r in ex["P"]], "tau": q(ex["tau"]), "eps": q(ex["eps"]),
                    "N1": [[q(v) for v in r] for r in ex["N1"]], "N2": [[q(v) for v in r] for r in ex["N2"]],
                    "P_float": [[float(v) for v in r] for r in ex["P"]], "eps_float": float(ex["eps"])}
        return None

    def verify_data(self, data: dict, gains: Gains, disturbance: Disturbance) -> Recheck:
        """Re-derive the verdict exactly, with no solver.

        ``infeasible`` only if the necessary condition k3 < L_dot re-checks for the file's
        gains and L_dot; ``certified`` only if every LMI block re-checks exactly (LDL^T) and in
        float with the multiplier identity exact; ``unknown`` otherwise.
        """
        unknown = Verdict.UNKNOWN
        if not isinstance(data, dict):
            return Recheck(unknown, "no finite-time evidence")
        try:
            kind = data["kind"]
            if kind == "finite-time-necessary-condition":
                k3, Ld = Fraction(data["k3"]), Fraction(data["L_dot"])
                if k3 != gains.as_fractions()[2] or disturbance.L_dot is None or Ld != Fraction(disturbance.L_dot):
                    return Recheck(unknown, "the data's k3 / L_dot do not match the file's gains and disturbance")
                if k3 < Ld:
                    return Recheck(Verdict.INFEASIBLE,
                                   f"k3 = {k3} < L_dot = {float(Ld):.6g}: finite-time convergence is impossible")
                return Recheck(unknown, f"k3 = {k3} >= L_dot: the necessary condition does not rule it out")
            if kind == "finite-time-lmi":
                fr = lambda M: [[Fraction(v) for v in r] for r in M]  # noqa: E731
                ex = {"k": tuple(Fraction(v) for v in data["k"]), "Ldot2": Fraction(data["Ldot2"]),
                      "P": fr(data["P"]), "tau": Fraction(data["tau"]), "eps": Fraction(data["eps"]),
                      "N1": fr(data["N1"]), "N2": fr(data["N2"])}
        except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
            return Recheck(unknown, f"malformed finite-time data ({exc})")
        if kind != "finite-time-lmi":
            return Recheck(unknown, f"unknown finite-time data kind {kind!r}")
        if ex["k"] != gains.as_fractions():
            return Recheck(unknown, "the certificate's gains differ from the file's gains")
        if disturbance.L_dot is None or ex["Ldot2"] < Fraction(disturbance.L_dot) ** 2:
            return Recheck(unknown, "the certificate covers a smaller L_dot than the file claims")
        try:
            rep = verify_finite_time(ex)
        except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError) as exc:
            return Recheck(unknown, f"malformed finite-time data ({exc})")
        if rep["passed"]:
            return Recheck(Verdict.CERTIFIED, "every LMI block re-checked exactly (LDL^T) and in float; "
                                              "multiplier identity exact")
        return Recheck(unknown, "; ".join(rep["failures"][:3]) or "identity or sign conditions failed")

    def explain(self, gains: Gains, disturbance: Disturbance, options: Any = None) -> str:
        """The necessary condition and the LMI's meaning, with the user's numbers."""
        build_options(FiniteTimeOptions, self.name, options)
        Ld = disturbance.L_dot
        lines = ["Finite-time certificate (Lipschitz disturbance ||xi_dot|| <= L_dot), W = Z + xi.",
                 "  Necessary: k3 >= L_dot (on S = 0: Z = -xi and ||Z'|| <= k3).",
                 f"  Here k3 = {gains.k3:g}, L_dot = {Ld}."]
        if Ld is not None and gains.k3 < Ld:
            lines.append("  => practically stable at best, not finitely convergent, for this disturbance.")
        return "\n".join(lines)
