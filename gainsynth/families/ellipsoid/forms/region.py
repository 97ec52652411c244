"""The region form of the ``ellipsoid`` family: a 3-state V certified on {||S|| <= sbar^2} only.

theory.md §II.9.  With x = (1, s, s^2, a, b, s b) the certificate's function is
F = r^(-1/2) x'(Qw + N1)x + x'(Qu + N2)x (+ the perpendicular part).  For 0 < s <= sbar,

    x'(Qw + N1)x + s x'(Qu + N2)x = (1 - s/sbar) x'(Qw + N1)x + (s/sbar) x'(Qw + N1 + sbar (Qu + N2))x,

so Qw + N1 <= 0 and Qw + N1 + sbar (Qu + N2) <= 0 (likewise Pi_w, Pi_w + sbar Pi_u) give F <= 0,
i.e. V' <= -(alpha1 r^(-1/2) + alpha2)(V - 1), on the region.  No unweighted entry has to be <= 0
on its own any more, which is what made the global 3-state form impossible for k2 > 0 = k4
(§II.2b) and loose for tiny kappa4.  With {V <= 1} inside the region ((P^-1)_11 < sbar^2) the set is
invariant; it attracts once every trajectory ends up in the region for good, which an *outer*
argument proves: the k4 = 0 energy argument of §II.8 (r <= r_K ultimately) or an already verified
certificate whose ||S|| bound (over its set, or ultimate) lies inside the region.  Links chain:
each link's set is the next one's outer argument, and a smaller region gives a tighter V.

Nothing here certifies anything on its own: :func:`verify_region_data` re-checks every link and the
chain exactly (``exact`` conventions: float eigenvalues plus LDL^T over Q).
"""
from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from gainsynth import verify as V
from gainsynth._rational import fast_rationals
from gainsynth.conic import SvecRows, clarabel_solve, stack_fixed
from gainsynth.families.ellipsoid.bounds import _inv3, whole_space_bounds
from gainsynth.families.ellipsoid.certificate import EllipsoidCertificate, certificate_from_P_data
from gainsynth.families.ellipsoid.sdp import BLOCKS, ZeroPattern, finish_solve, form_for
from gainsynth.families._blocks import X_EXPS_ELLIPSOID, multiplier_residual
from gainsynth.families.ellipsoid.exact import (D2_LATTICE, EXACT_MARGIN, FLOAT_REL_MARGIN, S0, exact_data,
                                               rebuild_check_blocks)
from gainsynth.families.ellipsoid.form import Bounds, CheckReport, SearchLog
from gainsynth.families.schema import CertificateDataError, Schema
from gainsynth.families.ellipsoid.forms.gsta import normalised_kappa, outer_constants
from gainsynth.families.ellipsoid.forms.whole_space import (WHOLE_SPACE_DERIVED, WHOLE_SPACE_FREE,
                                                      WHOLE_SPACE_IGNORED, rebuild_whole_space)

__all__ = ["REGION_PATTERN", "RegionSDP", "RegionForm", "region_links", "link_bound"]

#: The kind of the k4 = 0 energy outer argument (theory.md §II.8), as files store it; the other kind
#: is "certificate".  Not the energy *form*: an argument about E(S, Z), not a V.
ENERGY_ARGUMENT = "energy"
#: The search's stand-in pattern for a link (alpha2 = 0 start, no structure): links are 3-state data.
REGION_PATTERN = ZeroPattern("region")
#: The region's radius sits this much above the outer bound (relative, in s = ||S||^(1/2)).
SBAR_SLACK = Fraction(1, 10**6)
#: (P^-1)_11 <= (1 - CAP_SLACK) sbar^2 in the SDP, so the exact strict inequality survives rounding.
CAP_SLACK = 1e-6
#: At most this many links, and a link is kept only when it is this much tighter in ||Z||.
MAX_LINKS = 4
LINK_GAIN = 0.005
#: Region radii tried per link: sbar = s_min (3/2)^j, J_START <= j < SBAR_PROBES (up to ~38 x s_min),
#: the smallest that works, then j < J_START (J_START = 0 for a first link from the energy argument).
SBAR_PROBES = 10
J_START = 1
#: A further link is tried only when the last one's ||S|| bound put the region this much lower (in s):
#: measured on the bench grid, a second link from a region within 3 % of the first only repeated it.
LINK_SHRINK = 0.9
#: Region blocks: (name, weighted block, unweighted block) combined as W + sbar U.
REGION_BLOCKS = (("weighted", "weighted", None), ("region", "weighted", "unweighted"),
                 ("perp_weighted", "perp_weighted", None), ("perp_region", "perp_weighted", "perp_unweighted"))


class RegionSDP:
    """The max-margin SDP of one region link, on the compiled data of the 3-state form.

    Same variable vector and objective modes as :class:`ConicEllipsoidSDP` (whose block
    coefficients it combines per solve); the unweighted blocks enter only through W + sbar U, and a
    second Schur block keeps {V <= 1} inside the region: (P^-1)_11 <= (1 - CAP_SLACK) sbar^2."""

    def __init__(self, base, sbar: float):
        if base.form.structured_P or base.form.zero:
            raise ValueError("the region form is built on the 3-state form's data (no structural zeros)")
        self.base = base
        self.sbar = float(sbar)
        self.which = base.which
        self.form = REGION_PATTERN
        self.n_solves = 0
        self.solver_seconds = 0.0
        self._svec = {n: SvecRows(tuple(range(base.C0[w].shape[0]))) for n, w, _ in REGION_BLOCKS}
        # (Pt^-1)_11 <= (1 - CAP_SLACK) sbar^2 / dz0^2 (scaled units): {V <= 1} inside the region
        self._cap_rows = base.schur_rows(0, level_var=False,
                                         level=(1 - CAP_SLACK) * self.sbar ** 2 / base.dz[0] ** 2)

    def assemble(self, theta, level: float) -> tuple:
        """Clarabel data (q, A, b, cones, column of the level) of ``max lam`` at level t."""
        import clarabel
        b = self.base
        coeffs = {n: b._block_coeffs(n, theta) for n in BLOCKS}
        A_rows, b_rows, cones = [b.A_lin], [b.b_lin], [clarabel.NonnegativeConeT(b.A_lin.shape[0])]
        for name, w, u in REGION_BLOCKS:
            C, G = coeffs[w]
            if u is not None:
                Cu, Gu = coeffs[u]
                C, G = C + self.sbar * Cu, G + self.sbar * Gu
            sv = self._svec[name]
            Ab, bb = sv.neg_block(C, G)
            Ab[sv.diag, b.i_lam] += 1.0
            A_rows.append(Ab)
            b_rows.append(bb)
            cones.append(clarabel.PSDTriangleConeT(sv.m))
        for Ak, bk, mk in b.fixed_psd_blocks() + [self._cap_rows]:
            A_rows.append(Ak)
            b_rows.append(bk)
            cones.append(clarabel.PSDTriangleConeT(mk))
        q, fixed, val = b._objective(None, level)
        A, rhs, col = stack_fixed(A_rows, b_rows, fixed, val)
        return q, A, rhs, cones, fixed, val, col

    def solve(self, theta, *, level=None, lam_fixed=None, options=None):
        """``(status, values or None, lam, t)`` as :meth:`ConicEllipsoidSDP.solve` (max-margin mode)."""
        if lam_fixed is not None:
            raise ValueError("the region SDP has the max-margin mode only")
        q, A, rhs, cones, fixed, val, col = self.assemble(np.asarray(theta, float), level)
        sol, status, dt = clarabel_solve(q, A, rhs, cones, options)
        status, vals = finish_solve(self, self.base, sol, status, dt, fixed, val)
        if vals is None:
            return status, None, None, None
        vals["dlam_dt"] = -float(np.dot(np.asarray(sol.z), col))
        return status, vals, vals["lam"], vals["t"]

    @staticmethod
    def dlam_dtheta(vals, m):
        """No alpha sensitivity on this path (the search then compares both neighbours)."""
        return None


# ----------------------------------------------------------------------------- exact helpers
def link_bound(link: dict) -> Bounds:
    """Bounds of a verified link (3-state data on its region)."""
    return whole_space_bounds(link["P"], link["k"], link["L"])


def _r_of(bounds: Bounds) -> Fraction | None:
    """A bound on ||S|| that every trajectory ends up below for good, from a *verified* certificate
    or link's bounds: the smallest of them (direct over {V <= 1}, or ultimate: cascade, section,
    energy cascade; each holds on an invariant set every trajectory approaches, theory.md §II.4), as
    the exact value of that outward-rounded float (None if it is not finite)."""
    return Fraction(bounds.S) if math.isfinite(bounds.S) else None


def _sbar_above(r_bound: Fraction, sh: Fraction) -> Fraction:
    """A rational normalised sbar just above the bound: (sbar sh)^2 > r_bound (physical ||S||)."""
    s = Fraction(math.sqrt(float(r_bound)) / float(sh) * (1 + 1e-6)).limit_denominator(10**6)
    while (s * sh) ** 2 <= r_bound:
        s *= 1 + SBAR_SLACK
    return s


# ----------------------------------------------------------------------------- search
def region_links(nz, outer: dict, search_fn, statuses: dict, tally: dict, bisect_steps: int,
                 z_to_beat: float = math.inf) -> dict | None:
    """Build the chain of region links from ``outer``; the exact data of the tightest chain, or None.

    ``outer``: ``{"kind": "energy", "mu", "sL", "r_K"}`` (normalised, k4 = 0) or
    ``{"kind": "certificate", "form": <its form>, "ex": <verified exact data>}``.  ``search_fn`` is
    ``ellipsoid.level_search.search`` (passed in: this module does not import the search).
    Links are added while each tightens ||Z|| by LINK_GAIN over the one before; the chain is
    returned only if its last link beats ``z_to_beat`` (physical ||Z||) by LINK_GAIN.  Every link
    passed its own exact check; the caller re-checks the whole chain (:func:`verify_region_data`)
    before anything is reported."""
    sh = nz.sh
    r_prev = (outer["r_K"] * sh * sh if outer["kind"] == ENERGY_ARGUMENT
              else _r_of(outer["form"].bounds(outer["ex"])))
    if r_prev is None:
        return None
    base_form = form_for("3-state", False, nz.kappa[3] == 0)
    links: list = []
    best_z = math.inf          # a first link looser than the outer set still shrinks the region
    for _ in range(MAX_LINKS):
        # from the energy argument's r_K (far above the attractor) the smallest region comes first
        j_start = 0 if (outer["kind"] == ENERGY_ARGUMENT and not links) else J_START
        link = _link(nz, _sbar_above(r_prev, sh), base_form, search_fn, statuses, tally, bisect_steps, j_start)
        if link is None:
            break
        b = link_bound(link)
        z = b.Z
        if z >= best_z * (1 - LINK_GAIN):
            break
        links.append(link)
        best_z = z
        r_next = _r_of(b)
        if r_next is None or r_next > r_prev * LINK_SHRINK ** 2:
            break
        r_prev = r_next
    if not links or best_z >= z_to_beat * (1 - LINK_GAIN):
        return None
    out_data = ({"kind": ENERGY_ARGUMENT, "mu": outer["mu"], "sL": outer["sL"]} if outer["kind"] == ENERGY_ARGUMENT
                else {"kind": "certificate", "form": outer["form"], "ex": outer["ex"]})
    return {"form": "region", "k": nz.k, "L": nz.L, "outer": out_data, "links": links}


def _link(nz, s_min: Fraction, base_form, search_fn, statuses, tally, bisect_steps,
          j_start: int) -> dict | None:
    """One link on the smallest region that works: sbar = s_min (3/2)^j for j = j_start, j_start + 1,
    ... (a smaller region relaxes the LMI W + sbar U but caps the ellipsoid's reach in s; measured,
    the bound is mostly best just above the feasible threshold) whose float candidates pass the
    exact check, then j < j_start.  The exact link data, or None."""
    def solve_at(j):
        sbar = Fraction(float(s_min) * 1.5 ** j).limit_denominator(10**6)   # small exact numbers
        while sbar < s_min:
            sbar *= 1 + SBAR_SLACK
        su, d2 = _units_for(nz, float(sbar))
        nzd = dataclasses.replace(nz, d2=d2, s_unit=su)
        sdp = RegionSDP(_base_sdp(su, d2, base_form), float(sbar))
        pts, polish = search_fn(nzd, REGION_PATTERN, sdp, statuses, bisect_steps, outer=True)
        tally["n"] += sdp.n_solves
        tally["sec"] += sdp.solver_seconds
        return (sbar, nzd, pts, polish) if pts else None

    # the first j from j_start up whose float candidates pass the exact check (on the bench grid the
    # threshold sat at j = 2; j = 0 and 1 cost an infeasible search of 13 solves each, and where
    # j = 1 and j = 2 both worked the bounds agreed to 1e-5); the float check's relative margin can
    # fail at large sbar (block norms ~1e4), so the smaller radii are the last resort
    for j in list(range(j_start, SBAR_PROBES)) + list(range(j_start)):
        got = solve_at(j)
        if got is None:
            continue
        sbar, nzd, pts, polish = got
        cands = list(pts) + ([None] if polish is not None else [])
        for p in cands:
            if p is None:
                p = polish()
                if p is None:
                    break
            _level, a1, a2, vals = p
            tally["exact_checks"] += 1
            ex = exact_data(nzd, base_form, vals, a1, a2)
            if ex is None:
                continue
            ex["sbar"], ex["s_unit"] = sbar, nzd.s_unit
            if _check_link(fast_rationals(ex))["passed"]:
                return ex
            statuses["discarded_by_recheck"] = statuses.get("discarded_by_recheck", 0) + 1
    return None


#: Scales of s inside the link SDPs: powers of two (compiled models are cached per scale).
S_UNITS = tuple(Fraction(2) ** j for j in range(1, 9))
_BASES: dict = {}


def _units_for(nz, sbar: float) -> tuple:
    """(s unit, d2) of a link: s is scaled by the power of two nearest sbar (s reaches sbar on the
    region), s^2 by that squared times d2 >= 1, where d2 keeps at least the gains' own s^2 scale."""
    su = min(S_UNITS, key=lambda u: abs(math.log(float(u) / max(sbar, 1e-300))))
    want = max(1.0, float(S0 * S0 * nz.d2) / float(su * su))
    return su, min(D2_LATTICE, key=lambda d: abs(math.log(float(d) / want)))


def _base_sdp(su: Fraction, d2: Fraction, form):
    """The compiled 3-state conic data at the s unit ``su`` (once per process and key)."""
    from gainsynth.families.ellipsoid.sdp import ConicEllipsoidSDP
    key = (su, d2)
    if key not in _BASES:
        _BASES[key] = ConicEllipsoidSDP((su, su * su * d2, Fraction(1)), form)
    return _BASES[key]


# ----------------------------------------------------------------------------- exact re-check
def _check_link(exq: dict) -> dict:
    """Float + exact check of one link's blocks (W, W + c U for both parts, P > 0, tau >= 0), the
    multiplier identity and (P^-1)_11 < (sbar sh)^2.  ``exq``: the link's data on GMP rationals."""
    k, Lq = exq["k"], exq["L"]
    sh = Lq / k[0]
    sbar = exq["sbar"]
    fails = []
    if not sbar > 0:
        return {"passed": False, "failures": ["sbar > 0 required"], "float": None, "exact": None}
    bq, bf, tau_q = rebuild_check_blocks(exq)
    c_q = sbar * sh * exq["fu"] / exq["fw"]          # sbar (physical) in the scaled blocks' units

    def combined(bl, c):
        out = {"P": bl["P"]}
        for name, w, u in REGION_BLOCKS:
            M = bl[w][0] if u is None else bl[w][0] + bl[u][0] * c
            out[name] = (M, "<=0")
        return out
    fc = V.float_check(combined(bf, float(c_q)), FLOAT_REL_MARGIN)
    xc = V.exact_check(combined(bq, c_q), EXACT_MARGIN)
    tc = V.exact_check({"tau": tau_q}, Fraction(0))
    fails += fc.failures() + xc.failures + tc.failures
    ident = all(v == 0 for v in multiplier_residual(exq["N1"], exq["N2"], X_EXPS_ELLIPSOID).values())
    if not ident:
        fails.append("multiplier identity r^-1/2 x'N1x + x'N2x == 0 does not hold exactly")
    a_ok = exq["alpha1"] > 0 and exq["alpha2"] >= 0
    if not a_ok:
        fails.append("alpha1 > 0 and alpha2 >= 0 required")
    # (P^-1)_11 once P > 0 is proved exactly (it is one of the exact blocks)
    r_in = _inv3(exq["P"])[0][0] if xc.passed else None
    inside = r_in is not None and r_in < (sbar * sh) ** 2
    if xc.passed and not inside:
        fails.append("{V <= 1} is not inside the region ((P^-1)_11 >= sbar^2)")
    passed = fc.passed and xc.passed and tc.passed and ident and a_ok and inside
    return {"passed": passed, "failures": fails, "float": fc, "exact": xc,
            "min_float_slack": min(-b.extreme_eig if b.sense == "<=0" else b.extreme_eig for b in fc.blocks)}


#: At most this many links in a stored chain (the search makes at most MAX_LINKS).
MAX_STORED_LINKS = 2 * MAX_LINKS
#: What a link stores: a 3-state certificate's free variables, its region and its s scale.
LINK_FREE = WHOLE_SPACE_FREE + ("sbar", "s_unit")


def _link_pattern(kappa: tuple) -> ZeroPattern:
    return form_for("3-state", False, kappa[3] == 0)


class RegionForm:
    """The region form (theory.md §II.9): 3-state links on ||S|| <= sbar^2 chained from an outer argument.

    ``outer_form(name)`` is the registry's look-up of the form an outer certificate names (injected,
    so this module does not import the registry); only forms with ``may_be_outer`` qualify."""

    name: ClassVar[str] = "region"
    opt_in: ClassVar[bool] = False
    may_be_outer: ClassVar[bool] = False
    exact_margin: ClassVar[Fraction] = EXACT_MARGIN
    float_margin: ClassVar[float] = FLOAT_REL_MARGIN

    #: A gain set and L this form certifies (k2 > 0 = k4: from the gsta certificate).
    example: ClassVar[tuple] = ((10, 2, 5, 0), 1.0)

    def __init__(self, outer_form):
        self._outer_form = outer_form

    def __repr__(self) -> str:
        return "RegionForm()"

    def applies(self, kappa: tuple) -> bool:
        """Any gains: a chain starts from the k4 = 0 energy argument or from another certificate."""
        return True

    def rebuild(self, stored: dict, k: tuple, Lq: Fraction) -> dict:
        st = Schema(stored, "ellipsoid (region)", ("outer", "links"), ("form", "k", "L"))
        st.same("form", "region")
        st.same("k", list(k))
        st.same("L", Lq)
        raw_links = st.raw("links")
        if not isinstance(raw_links, list) or not 1 <= len(raw_links) <= MAX_STORED_LINKS:
            raise CertificateDataError(f"ellipsoid (region).links must be a list of 1 to {MAX_STORED_LINKS} links")
        links = []
        for i, raw in enumerate(raw_links):
            ls = Schema(raw, f"ellipsoid (region).links[{i}]", ("sbar",),
                        LINK_FREE + WHOLE_SPACE_DERIVED + WHOLE_SPACE_IGNORED)
            link = rebuild_whole_space(ls, "3-state", k, Lq, S_UNITS, _link_pattern)
            link["sbar"] = ls.rational("sbar")
            links.append(link)
        os_ = Schema(st.raw("outer"), "ellipsoid (region).outer", ("kind",), ("mu", "sL", "form", "ex"))
        kind = os_.string("kind")
        if kind == ENERGY_ARGUMENT:
            Schema(os_.obj, "ellipsoid (region).outer", ("kind", "mu", "sL"))
            outer = {"kind": ENERGY_ARGUMENT, "mu": os_.rational("mu"), "sL": os_.rational("sL")}
        elif kind == "certificate":
            Schema(os_.obj, "ellipsoid (region).outer", ("kind", "ex"), ("form",))
            oex = os_.raw("ex")
            name = os_.string("form") if os_.has("form") else (oex.get("form") if isinstance(oex, dict) else None)
            form = self._outer_form(name) if isinstance(name, str) else None
            if form is None or not form.may_be_outer:
                raise CertificateDataError(f"ellipsoid (region).outer: {str(name)[:40]!r} is not a form a chain can "
                                    "start from")
            try:
                outer = {"kind": "certificate", "form": form, "ex": form.rebuild(oex, k, Lq)}
            except CertificateDataError as exc:
                raise CertificateDataError(f"ellipsoid (region).outer: {exc}") from None
        else:
            raise CertificateDataError("ellipsoid (region).outer.kind must be 'energy' or 'certificate', "
                                       f"got {kind[:40]!r}")
        return {"form": "region", "k": list(k), "L": Lq, "outer": outer, "links": links}

    def free_variables(self, ex: dict) -> dict:
        outer = ex["outer"]
        if outer["kind"] == ENERGY_ARGUMENT:
            o = {"kind": ENERGY_ARGUMENT, "mu": outer["mu"], "sL": outer["sL"]}
        else:
            o = {"kind": "certificate", "form": outer["form"].name, "ex": outer["form"].free_variables(outer["ex"])}
        links = [{key: lk["d2_used"] if key == "d2" else lk[key] for key in LINK_FREE} for lk in ex["links"]]
        return {"outer": o, "links": links}

    def bounds(self, ex: dict) -> Bounds:
        """Every link's set is invariant and attracting; the chain ends with its tightest link."""
        return link_bound(ex["links"][-1])

    def lyapunov_data(self, ex: dict) -> dict:
        """V is the last link's."""
        return ex["links"][-1]

    def evidence(self, cert: EllipsoidCertificate) -> dict:
        """Outer argument, each link's region ||S|| <= sbar^2 (physical), and the decay on the last."""
        ex = cert.exact
        sh = float(ex["L"]) / float(ex["k"][0])
        region = {"outer": ex["outer"]["kind"], "sbar_normalised": [str(lk["sbar"]) for lk in ex["links"]],
                  "region_S": [(float(lk["sbar"]) * sh) ** 2 for lk in ex["links"]]}
        rate = ("V' <= -alpha1 ||S||^(-1/2) (V - 1) on the region ||S|| <= "
                f"{region['region_S'][-1]:.4g}, which every trajectory enters and keeps "
                f"({region['outer']} outer argument, {len(region['region_S'])} link(s))")
        return {"objective": "level of (P^-1)_33 (Z bound); the cascade S bound is increasing in it",
                "rate": rate, "region": region}

    def certificate(self, ex: dict) -> EllipsoidCertificate:
        """V is the last link's; its decay holds on that link's region, entered after the outer phase."""
        sh = float(ex["L"]) / float(ex["k"][0])
        return certificate_from_P_data(ex["links"][-1], self.bounds(ex), ex, self.name,
                                       decay_region_S=(float(ex["links"][-1]["sbar"]) * sh) ** 2, outer_phase_note=(
            "region form: V' <= -(alpha1 ||S||^(-1/2) + alpha2)(V - 1) holds on ||S|| <= sbar^2, which every "
            "trajectory enters and keeps after a first phase (the outer argument, theory.md II.9); no envelope "
            "or entry time from t = 0 is claimed."))

    def verify(self, ex: dict) -> CheckReport:
        """The outer argument, every link, and that each link's region holds the previous set
        ((previous bound on ||S||) < sbar^2, physical)."""
        k, Lq = tuple(ex["k"]), ex["L"]
        sh = Lq / k[0]
        fails: list = []
        outer = ex["outer"]
        r_prev = None                  # the previous set's bound on ||S|| (physical, exact)
        if outer["kind"] == ENERGY_ARGUMENT:
            kap = normalised_kappa(k, Lq)
            oc = outer_constants(kap[1], kap[2], outer["mu"], outer["sL"])
            if kap[3] != 0 or oc is None:
                fails.append("the energy outer argument needs k2 > 0 = k4 and its premises")
            else:
                r_prev = oc["r_K"] * sh * sh
        else:
            orep = outer["form"].verify(outer["ex"])
            if orep.passed:
                r_prev = _r_of(outer["form"].bounds(outer["ex"]))
            else:
                fails.append("the outer certificate fails its re-check: " + "; ".join(orep.failures[:2]))
        reports = []
        for i, link in enumerate(ex["links"]):
            rep = _check_link(fast_rationals(link))
            reports.append(rep)
            if not rep["passed"]:
                fails += [f"link {i}: {f}" for f in rep["failures"][:3]]
                break
            if r_prev is None or not r_prev < (link["sbar"] * sh) ** 2:
                fails.append(f"link {i}: the previous set's ||S|| bound is not inside its region (the outer "
                             "argument does not bring every trajectory into it for good)")
                break
            r_prev = _r_of(link_bound(link))
        passed = not fails and len(reports) == len(ex["links"])
        last = reports[-1] if reports else None
        return CheckReport(passed, fails, EXACT_MARGIN, FLOAT_REL_MARGIN, last["float"] if last else None,
                           last["exact"] if last else None, passed,
                           min_float_slack=min((r.get("min_float_slack", -math.inf) for r in reports),
                                               default=-math.inf))

    def attempt(self, nz, outer: dict, log: SearchLog, bisect_steps: int, z_to_beat: float, search_fn,
                check) -> tuple | None:
        """A chain from ``outer`` (energy argument or a verified certificate with its form), kept when
        it beats ``z_to_beat`` in ||Z||; the whole chain re-checked: ``(ex, report)`` or None."""
        log.tried.append(self.name)
        tally: dict[str, Any] = {"n": 0, "sec": 0.0, "exact_checks": 0}
        ex = region_links(nz, outer, search_fn, log.statuses, tally, bisect_steps, z_to_beat)
        log.n_solves += tally["n"]
        log.solver_seconds += tally["sec"]
        log.exact_checks += tally["exact_checks"]
        if ex is None:
            return None
        log.exact_checks += 1
        rep = check(self, ex)
        if not rep.passed:
            log.count("discarded_by_recheck")
            return None
        return ex, rep
