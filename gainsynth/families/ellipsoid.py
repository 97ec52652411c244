"""The ``ellipsoid`` family: an attractive invariant ellipsoid for ||xi|| <= L.

V = zeta^T (P (x) I3) zeta with zeta = [S/||S||^(1/2); S; Z] and the certificate

    V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1)      for every ||xi|| <= L,

so {V <= 1} is invariant and attracts every trajectory.  Derivation, proofs and
the meaning of every block: ``docs/theory.md (Part II)``.

Pipeline of :meth:`EllipsoidFamily.certify`:

1. normalise the loop (S in units (L/k1)^2, Z in units L, time in L/k1^2), which leaves
   three gain parameters kappa2, kappa3, kappa4 (``ellipsoid_exact.Normalisation``);
2. pick the structure(s) for the gain pattern (``ellipsoid_search.forms_for``: 3-state,
   energy with alpha2 = 0 and p22 = kappa4 p33, or the 2-state Moreno-Osorio form for
   k2 = k4 = 0);
3. solve the SDP through compiled Clarabel conic data (``ellipsoid_conic``, built once per
   process and form): bisection on the level of (P^-1)_33 for the max-margin problem and a
   short search on alpha1 from fixed starts (``ellipsoid_search``; no history);
4. round the best float candidate to rationals, project it exactly onto the form's identities,
   map it *exactly* to physical units and re-check every block in float (eigenvalues) and
   exactly (LDL^T over Q), plus the multiplier identity, the declared zero rows (exact) and
   P > 0 (``ellipsoid_exact``).  Only a point that passes every check is ``certified``;
5. k2 > 0 = k4: the gsta form first; a loose certificate (||Z|| > 1.12 L), or none, is refined by
   region links, 3-state V's certified on ||S|| <= sbar^2 only (``ellipsoid_tries``,
   ``ellipsoid_region``, theory.md §II.9).
"""
from __future__ import annotations

import dataclasses
import time
from fractions import Fraction
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gainsynth import verify as V
from gainsynth.errors import BadInputError
from gainsynth.families.base import MethodResult, Recheck, Verdict, build_options
from gainsynth.families.ellipsoid_certificate import EllipsoidCertificate, certificate_from_exact
from gainsynth.families.ellipsoid_core import to_array
from gainsynth.families.ellipsoid_exact import (EXACT_MARGIN, FLOAT_REL_MARGIN, S0, Normalisation,
                                               d2_candidates, exact_data, to_jsonable)
from gainsynth.families.ellipsoid_verify import recheck_data, verify_exact_data
from gainsynth.families.ellipsoid_search import _CACHE, forms_for, sdp_for, search
from gainsynth.families.ellipsoid_tries import try_gsta, try_gsta_curve, try_region
from gainsynth.gains import DisturbanceBound, Gains, initial_state

__all__ = ["EllipsoidFamily", "EllipsoidOptions", "EllipsoidCertificate", "FORM_NAMES",
           "verify_exact_data", "Normalisation", "S0", "_CACHE"]

#: Structures the search may try (``forms_for`` orders them for the gains; "gsta" is tried first
#: when k2 > 0 = k4, theory.md §II.8).
FORM_NAMES = ("3-state", "energy", "2-state", "gsta", "gsta-curve", "region")
#: Forms tried only when named in the ``forms`` option: the gsta curve variant (theory.md §II.8b)
#: costs 20-70 s where it is needed (CVXPY rebuilds its problem per solve), which a default certify
#: or a sweep should not pay for every k2 > 0 = k4 gain set the plain gsta form misses.
OPT_IN_FORMS = ("gsta-curve",)
#: A certificate with ||Z|| > LOOSE_Z L gets up to LOOSE_TRIES more s^2 scales (the bound can depend
#: on d2 by 10-20 % for kappa2 < 1e-4, e.g. k = (26.09, 0.0606, 0.317, 0.0321), L = 0.516).
LOOSE_Z = 1.12
LOOSE_TRIES = 3
#: ... and stops at the first retry that is not this much tighter (on the bench grid the energy
#: form's retries moved ||Z|| by < 0.2 %, at 6-8 solves each)
LOOSE_GAIN = 0.01


@dataclass(frozen=True)
class EllipsoidOptions:
    """Options of the ``ellipsoid`` method.

    Parameters
    ----------
    x0 : sequence of 6 floats, optional
        Initial state (S1, S2, S3, Z1, Z2, Z3): the time after which V <= 1.01 is reported.
    bisect_steps : int
        Bisection steps of the level search (>= 1; more gives a slightly tighter bound).
    forms : str or sequence of str, optional
        Restrict the Lyapunov structures tried ("3-state", "energy", "2-state", "gsta"); by default
        the gains decide.  "gsta-curve" (k2 > 0 = k4 only; 20-70 s) is tried only when named here.
    """

    x0: tuple[float, ...] | None = None
    bisect_steps: int = 5
    forms: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", initial_state("ellipsoid option x0", self.x0))
        if isinstance(self.bisect_steps, bool) or not isinstance(self.bisect_steps, int) or self.bisect_steps < 1:
            raise BadInputError(f"ellipsoid option bisect_steps must be an integer >= 1, got {self.bisect_steps!r}")
        if self.forms is not None:
            want = (self.forms,) if isinstance(self.forms, str) else tuple(self.forms)
            bad = [f for f in want if f not in FORM_NAMES]
            if bad or not want:
                raise BadInputError(f"ellipsoid option forms must name some of {', '.join(FORM_NAMES)}, "
                                    f"got {self.forms!r}")
            object.__setattr__(self, "forms", want)


#: Normalised gains beyond this (or below its inverse, when non-zero) cannot be posed to the
#: float SDP: the solver's data would overflow or vanish.
KAPPA_RANGE = 1e100


def _unrepresentable(gains: Gains, L: float) -> str:
    """Why the normalised gains cannot be posed to the float SDP, or "" when they can."""
    k1, k2, k3, k4 = gains.as_fractions()
    Lq = Fraction(L)
    kappa = {"kappa2 = k2 L/k1^2": k2 * Lq / k1**2, "kappa3 = k3/k1^2": k3 / k1**2,
             "kappa4 = k4 L^2/k1^4": k4 * Lq**2 / k1**4, "L/k1": Lq / k1}
    for name, q in kappa.items():
        if q != 0 and not (1 / KAPPA_RANGE <= abs(q) <= KAPPA_RANGE):
            digits = len(str(abs(q.numerator))) - len(str(q.denominator))
            return (f"the normalised gain {name} is about 1e{digits}, outside the range "
                    f"[1e-100, 1e100] the float SDP can represent; rescale the problem (time or "
                    f"units) so that the gains are of moderate size")
    return ""


def _region_evidence(ex: dict) -> dict:
    """The region chain in the evidence: outer argument and each link's region ||S|| <= sbar^2."""
    sh = float(ex["L"]) / float(ex["k"][0])
    return {"outer": ex["outer"]["kind"], "sbar_normalised": [str(lk["sbar"]) for lk in ex["links"]],
            "region_S": [(float(lk["sbar"]) * sh) ** 2 for lk in ex["links"]]}


class EllipsoidFamily:
    """Attractive invariant ellipsoid for the bounded disturbance ||xi|| <= L."""

    name: ClassVar[str] = "ellipsoid"

    Options: ClassVar[type] = EllipsoidOptions

    def certify(self, gains: Gains, disturbance: DisturbanceBound, options: Any = None) -> MethodResult:
        """Search an attractive invariant ellipsoid, then re-check it exactly.

        Parameters
        ----------
        gains : Gains
        disturbance : DisturbanceBound
            The bound ``L`` on ||xi||.
        options : EllipsoidOptions or mapping, optional

        Returns
        -------
        MethodResult
            ``certified`` only after the float and exact re-check, with both bounds (||S||, ||Z||);
            otherwise ``unknown`` with the reason (this family has no infeasibility proofs).
        """
        opts = build_options(EllipsoidOptions, self.name, options)
        x0, bisect_steps, forms = opts.x0, opts.bisect_steps, opts.forms
        t_start = time.perf_counter()
        out_of_range = _unrepresentable(gains, disturbance.L)
        if out_of_range:
            return self._unknown(out_of_range, {}, t_start, {"n": 0, "sec": 0.0, "exact_checks": 0})
        nz = Normalisation.of(gains, disturbance.L)
        statuses: dict = {}
        cands = forms_for(nz.kappa)
        if forms is not None:
            cands = [f for f in cands if f.name in forms]
        tally = {"n": 0, "sec": 0.0, "exact_checks": 0}
        best = None
        tried: list[str] = []
        curve = forms is not None and "gsta-curve" in forms
        region = forms is None or "region" in forms
        if nz.kappa[1] > 0 and nz.kappa[3] == 0:
            # gsta (fast, tight where kappa(sbar)/2k3 is mild), then region links from its set or, when
            # it failed, from the energy argument; the slow curve variant only when asked for
            if forms is None or "gsta" in forms:
                best = try_gsta(nz, statuses, tally, tried)
            if region and (best is None or best[0].Z_norm > LOOSE_Z * float(nz.L)):
                best = try_region(nz, best, statuses, tally, tried, bisect_steps) or best
            if best is None and curve:
                best = try_gsta_curve(nz, statuses, tally, tried)
        # pass 1: every (s^2 scale, form) from the alpha1 start only; pass 2: with the outer alpha1 grid
        # (a far alpha1 certifies, but looser than the start at a better-scaled d2: try that first)
        d2s = d2_candidates(float(nz.kappa[1]), float(nz.kappa[3]))
        plan = [(d2, form, outer) for outer in (False, True) for d2 in d2s for form in cands]
        for d2, form, outer in (() if best is not None else plan):
            got = self._certify_at(nz, form, d2, outer, statuses, tally, bisect_steps)
            tried.append(f"{form.name} (d2 = {d2}{', alpha grid' if outer else ''})")
            if got is not None:
                best = got + (form,)
                break                                  # the plan is ordered best first
        if best is not None and best[0].form not in ("gsta", "region") and best[0].Z_norm > LOOSE_Z * float(nz.L):
            # region links from this certificate; the retries at other s^2 scales only when they fail
            refined = try_region(nz, best, statuses, tally, tried, bisect_steps) if region else None
            best = refined or self._tighter(nz, best, plan, statuses, tally, bisect_steps)
        if best is None:
            why = ("no solved point passed the margin and the exact re-check "
                   f"(forms tried: {', '.join(tried) or 'none'})")
            if nz.kappa[1] > 0 and nz.kappa[3] == 0:
                why += ("; for k2 > 0 with k4 = 0 the global 3-state form has no certificate (theory.md "
                        "§II.2b), and neither the gsta form's inner LMI (§II.8) nor a region link (§II.9) "
                        "was feasible on the region the energy outer argument needs")
                if not (forms is not None and "gsta-curve" in forms):
                    why += ("; its slower curve variant (theory.md §II.8b, 20-70 s) is tried when asked "
                            "for: --form gsta-curve")
            return self._unknown(why, statuses, t_start, tally)
        cert, report, form = best
        return self._result(gains, disturbance, cert, report, statuses, t_start, tally, x0, form)

    def _tighter(self, nz, best, plan, statuses, tally, bisect_steps):
        """A loose-looking certificate (||Z|| > LOOSE_Z L): try other (s^2 scale, form) entries of the
        plan (the former d2 class of the same form first, then the plan's order; start alpha1 only),
        at most LOOSE_TRIES, until one fails to improve ||Z|| by the factor LOOSE_GAIN; keep the
        smallest ||Z|| (fixed order: deterministic).  Another form replaces the first only when it
        is that much tighter (the 3-state form's alpha2 > 0 is worth keeping otherwise)."""
        form = best[2]
        k2 = float(nz.kappa[1])
        legacy = Fraction(1 if k2 >= 0.01 else (10 if k2 >= 0.001 else 100))   # the former d2 classes
        order = [(legacy, form)] + [(d2, f) for d2, f, outer in plan if not outer]
        tried = {(best[0].exact.get("d2_used"), form.name)}
        n = 0
        for d2, f in order:
            if (d2, f.name) in tried:
                continue
            if n >= LOOSE_TRIES:
                break
            tried.add((d2, f.name))
            n += 1
            got = self._certify_at(nz, f, d2, False, statuses, tally, bisect_steps)
            if got is None or got[0].Z_norm >= best[0].Z_norm * (1 - LOOSE_GAIN):
                if got is not None and f is form and got[0].Z_norm < best[0].Z_norm:
                    best = got + (f,)
                break
            best = got + (f,)
        return best

    def _certify_at(self, nz, form, d2, outer, statuses, tally, bisect_steps):
        """Search ``form`` at the s^2 scale ``d2`` and exact-check its float candidates, best
        first; the first that re-checks as ``(certificate, report)``, else None."""
        nzd = dataclasses.replace(nz, d2=d2)
        sdp = sdp_for(form, d2)
        n0, s0 = sdp.n_solves, sdp.solver_seconds
        pts, polish = search(nzd, form, sdp, statuses, bisect_steps, outer=outer)
        got = None
        for _level, a1, a2, vals in pts:         # best float point first
            tally["exact_checks"] += 1
            got = self._verify_point(nzd, form, vals, a1, a2, statuses)
            if got is not None:
                break
        if got is None and polish is not None:
            extra = polish()
            if extra is not None:
                tally["exact_checks"] += 1
                got = self._verify_point(nzd, form, extra[3], extra[1], extra[2], statuses)
        tally["n"] += sdp.n_solves - n0
        tally["sec"] += sdp.solver_seconds - s0
        return got

    def _verify_point(self, nz, form, vals, a1, a2, statuses):
        ex = exact_data(nz, form, vals, a1, a2)
        if ex is None:
            statuses["discarded_by_projection"] = statuses.get("discarded_by_projection", 0) + 1
            return None
        rep = verify_exact_data(ex)
        if not rep["passed"]:
            statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
            return None
        return certificate_from_exact(nz, ex), rep

    def _unknown(self, why, statuses, t_start, tally) -> MethodResult:
        ev = {"verdict": "unknown", "reason": why, "solver_statuses": statuses,
              "n_solves": tally["n"], "solver_seconds": tally["sec"],
              "seconds": time.perf_counter() - t_start,
              "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": False}}
        return MethodResult(self.name, Verdict.UNKNOWN, f"Not certified: {why}.", ev)

    def _result(self, gains, dist, cert, rep, statuses, t_start, tally, x0, form):
        ex = cert.exact["links"][-1] if cert.form == "region" else cert.exact
        lem = cert.lemma1()
        ev = {
            "form": cert.form,
            "bounds": {"S_norm": cert.S_norm, "Z_norm": cert.Z_norm, "S_bound_kind": cert.S_bound_kind,
                       "S_direct": cert.S_direct, "S_cascade": cert.S_cascade},
            "P": cert.P.tolist(), "alpha1": cert.alpha1, "alpha2": cert.alpha2,
            "lemma1": lem,
            "verification": {"float_margin": FLOAT_REL_MARGIN, "exact": bool(rep["exact"].passed),
                             "exact_margin": str(EXACT_MARGIN), "identity_exact": rep["identity"],
                             "zero_rows": rep["zero_rows"], "zero_rows_exact": rep["zero_rows_exact"],
                             "min_float_slack": rep["min_float_slack"],
                             "blocks": [b.to_json() for b in rep["float"].blocks]},
            "multipliers": ({"tau": list(cert.tau), "N1": cert.N1.tolist(), "N2": cert.N2.tolist()}
                            if cert.N1 is not None else None),
            "exact": {"P": V.fractions_to_json(to_array(ex["P"])),
                      "alpha1": str(ex["alpha1"]), "alpha2": str(ex["alpha2"]),
                      "tau": [str(t) for t in ex["tau"]], "L": str(ex["L"]), "form": cert.form},
            "region": _region_evidence(cert.exact) if cert.form == "region" else None,
            "objective": "level of (P^-1)_33 (Z bound); the cascade S bound is increasing in it",
            "solver_statuses": statuses, "n_solves": tally["n"], "exact_checks": tally["exact_checks"],
            "solver_seconds": tally["sec"],
            "seconds": time.perf_counter() - t_start,
        }
        if cert.form == "gsta":
            ev["objective"] = "level of (P^-1)_22 of the gsta P (Z bound)"
            ev["gsta"] = {"P_normalised": V.fractions_to_json(to_array(ex["P"])), "alpha": str(ex["alpha"]),
                          "sbar": str(ex["sbar"]), "outer": {n: str(v) for n, v in ex["outer"].items()},
                          "region_S": float(ex["sbar"]) ** 2 * (float(ex["L"]) / float(ex["k"][0])) ** 2}
        if x0 is not None and cert.form in ("gsta", "region"):
            ev["entry"] = {"note": f"{cert.form} form: the entry time is only bounded once the trajectory is in "
                                   "the LMI region (after the outer phase, theory.md II.8, II.9); not reported"}
        elif x0 is not None:
            S0v, Z0v = np.asarray(x0[:3]), np.asarray(x0[3:])
            ev["entry"] = {"V0": cert.V(S0v, Z0v), "level": 1.01,
                           "T_entry": cert.entry_time(S0v, Z0v, 1.01),
                           "note": "time after which V <= 1.01; inside, ||Z|| <= sqrt(1.01)*Z_norm"}
        rate = ("V' <= -alpha1 ||S||^(-1/2) (V - 1) (alpha2 = 0: finite entry time, no exponential "
                "Lemma 1 estimate)" if cert.alpha2 == 0 else "V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1)")
        if cert.form == "region":
            rate = ("V' <= -alpha1 ||S||^(-1/2) (V - 1) on the region ||S|| <= "
                    f"{ev['region']['region_S'][-1]:.4g}, which every trajectory enters and keeps "
                    f"({ev['region']['outer']} outer argument, {len(ev['region']['region_S'])} link(s))")
        if cert.form == "gsta":
            rate = ("V = [phi(S); Z]'P[phi(S); Z], phi(S) = (||S||^(-1/2) + k2/k1) S; every trajectory enters "
                    "the region where V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) (energy argument) and keeps it")
        reason = (f"Certified ({cert.form} form): {{V <= 1}} is invariant and attracting for every "
                  f"||xi|| <= {dist.L:.4g}; ultimately ||Z|| <= {cert.Z_norm:.4g} and ||S|| <= "
                  f"{cert.S_norm:.4g} ({cert.S_bound_kind} bound); {rate}. Re-checked in float and exactly.")
        return MethodResult(self.name, Verdict.CERTIFIED, reason, ev, cert)

    # ---- certificate files (gainsynth.certfile) ----------------------------------------
    def certificate_data(self, result: MethodResult, gains: Gains, disturbance: DisturbanceBound) -> dict | None:
        """Everything needed to re-check without a solver: exact rationals plus floats."""
        cert = result.certificate
        if result.verdict is not Verdict.CERTIFIED or cert is None or not cert.exact:
            return None
        return {"kind": "ellipsoid", "form": cert.form, "exact": to_jsonable(cert.exact),
                "claimed": {"S_norm": cert.S_norm, "Z_norm": cert.Z_norm, "S_bound_kind": cert.S_bound_kind},
                "floats": {"P": np.asarray(cert.P, dtype=float).tolist(), "alpha1": cert.alpha1,
                           "alpha2": cert.alpha2, "tau": [float(t) for t in cert.tau],
                           "N1": None if cert.N1 is None else np.asarray(cert.N1, dtype=float).tolist(),
                           "N2": None if cert.N2 is None else np.asarray(cert.N2, dtype=float).tolist()}}

    def verify_data(self, data: dict, gains: Gains, disturbance: DisturbanceBound) -> Recheck:
        """Re-derive ``certified``: rebuild every block exactly from the rational data and re-derive
        the claimed bounds from P.  Anything less re-derives ``unknown`` (no infeasibility proofs)."""
        if not isinstance(data, dict) or data.get("kind") != "ellipsoid":
            return Recheck(Verdict.UNKNOWN, "no ellipsoid certificate in the evidence")
        ok, detail, bounds = recheck_data(data, gains, disturbance)
        return Recheck(Verdict.CERTIFIED if ok else Verdict.UNKNOWN, detail, bounds if ok else {})

    def explain(self, gains: Gains, disturbance: DisturbanceBound, options: Any = None) -> str:
        """The certificate's structure and the normalised gains, with the user's numbers."""
        build_options(EllipsoidOptions, self.name, options)
        nz = Normalisation.of(gains, disturbance.L)
        k1, k2, k3, k4 = gains.as_tuple()
        return "\n".join([
            "Ellipsoid certificate (bounded disturbance ||xi|| <= L).",
            f"  gains k = ({k1:g}, {k2:g}, {k3:g}, {k4:g}), L = {disturbance.L:.6g}",
            "  V = zeta^T (P (x) I3) zeta,  zeta = [S/||S||^(1/2); S; Z],  P > 0 (3x3)",
            "  r = ||S||, s = r^(1/2), u = S/r, a = u'Z, b = u'xi; x = (1, s, s^2, a, b, s b)",
            "  V' + (alpha1/s + alpha2)(V - 1) + (tau1/s + tau2 + tau3 s + tau4 s^2)(L^2 - ||xi||^2)",
            "     = (1/s) x'(Qw + N1)x + x'(Qu + N2)x + perpendicular terms   (N's vanish identically)",
            "  Qw + N1 < 0, Qu + N2 < 0, Pi_w < 0, Pi_u < 0  =>  V' <= -(alpha1/s + alpha2)(V - 1).",
            "  Bounds: ||Z|| <= sqrt((P^-1)_33); ||S|| <= min((P^-1)_11, r*), k1 r*^(1/2) + k2 r* = Zmax + L.",
            "  Region form (k2 > 0 = k4, or a loose certificate): Qw + N1 < 0 and Qw + N1 + sbar (Qu + N2) < 0",
            "     give the same decay on ||S|| <= sbar^2 only; an outer argument (energy, or a verified",
            "     certificate's ||S|| bound < sbar^2) brings every trajectory there for good (theory.md II.9).",
            f"  normalised gains: kappa2 = k2 L/k1^2 = {float(nz.kappa[1]):.4g}, "
            f"kappa3 = k3/k1^2 = {float(nz.kappa[2]):.4g}, kappa4 = k4 L^2/k1^4 = {float(nz.kappa[3]):.4g}",
            f"  physical floor: ||Z|| bound >= L = {disturbance.L:.4g}; "
            f"||S|| can reach ~ (2L/k1)^2 = {(2 * disturbance.L / k1) ** 2:.4g}",
        ])

    # ---- optional hooks (gainsynth.families.hooks), implemented in ellipsoid_hooks.py ----
    def floors(self, result: MethodResult, gains: Gains, disturbance: DisturbanceBound) -> dict | None:
        """The proven floors and certified/floor ratios for ``result.evidence["bounds"]``."""
        from gainsynth.families import ellipsoid_hooks
        return ellipsoid_hooks.floors(result, gains, disturbance)

    def cross_check(self, result: MethodResult, gains: Gains, disturbance: DisturbanceBound, options: Any = None):
        """The certified bounds attacked by simulation (quick mode), or None."""
        from gainsynth.families import ellipsoid_hooks
        return ellipsoid_hooks.cross_check(result, gains, disturbance, options)

    def summary(self, result: MethodResult) -> str | None:
        """The key numbers on the verdict line."""
        from gainsynth.families import ellipsoid_hooks
        return ellipsoid_hooks.summary(result)

    def details(self, result: MethodResult) -> list[str]:
        """The entry from ``x0`` under the verdict line."""
        from gainsynth.families import ellipsoid_hooks
        return ellipsoid_hooks.details(result)

    def cross_check_text(self, cc: dict) -> str:
        """What the cross-check found, in words."""
        from gainsynth.families import ellipsoid_hooks
        return ellipsoid_hooks.cross_check_text(cc)
