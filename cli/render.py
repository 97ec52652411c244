"""Human-readable rendering of reports (the JSON is the contract; this is for people)."""
from __future__ import annotations

import textwrap

from gainsynth.pipeline import CertifyReport


def _fmt(x) -> str:
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def certify_text(report: CertifyReport) -> str:
    g = report.gains
    d = report.disturbance
    lines = [f"gains k1={g.k1:g} k2={g.k2:g} k3={g.k3:g} k4={g.k4:g}; disturbance ||xi|| <= L = {d.L:.4g}"
             + (f", ||xi'|| <= L_dot = {d.L_dot:.4g}" if d.L_dot is not None else "")
             + (f"  (paper's default for {', '.join(d.defaulted)})" if d.defaulted else "")]
    for name, r in report.results.items():
        mark = "*" if name == report.required else " "
        lines.append(f"{mark}{name:<12} {r.verdict.value:<11} " + _key_numbers(name, r))
        for para in textwrap.wrap(abbreviate_numbers(r.reason), 96):
            lines.append(f"    {para}")
        lines.extend(_details(name, r))
    for name, cc in report.cross_check.items():
        j = cc.to_json()
        worst, ratio = j.get("worst", {}), j.get("ratio", {})
        what = (f"worst ||S|| {_fmt(worst.get('S_norm'))}, ||Z|| {_fmt(worst.get('Z_norm'))}; certified/simulated "
                f"S {_fmt(ratio.get('S_norm'))}, Z {_fmt(ratio.get('Z_norm'))}" if name == "ellipsoid"
                else "decay and settling within the T bound attacked")
        lines.append(f" cross-check  {name}: {j.get('runs')} runs, {what}; violations {len(j.get('violations', []))}")
        for v in j.get("violations", [])[:5]:
            lines.append(f"    VIOLATION: {v}")
    lines.append(f"(* = required method; exit {'0' if report.passed else '1'})")
    return "\n".join(lines)


#: Rationals longer than this are abbreviated in text output (the JSON keeps them whole).
MAX_DIGITS = 24


def abbreviate(q: str) -> str:
    """A long exact rational "p/q" as "1.2346e+05 (exact: 213 digits)"; short ones unchanged."""
    if len(q) <= MAX_DIGITS:
        return q
    from fractions import Fraction
    try:
        x = Fraction(q)
    except (ValueError, ZeroDivisionError):
        return q[:MAX_DIGITS] + "..."
    digits = sum(c.isdigit() for c in q)
    try:
        approx = f"{float(x):.6g}"
    except OverflowError:
        approx = ("-" if x < 0 else "") + f"~1e{len(str(abs(x.numerator))) - len(str(x.denominator))}"
    return f"{approx} (exact: {digits} digits)"


def abbreviate_numbers(text: str) -> str:
    """Abbreviate every long rational or integer inside ``text``."""
    import re
    return re.sub(r"-?\d+(?:/\d+)?", lambda m: abbreviate(m.group(0)), text)


def _details(name: str, r) -> list[str]:
    """Lines that only some options produce: the prop1 solver run, entry times, T bounds."""
    e = r.evidence
    out = []
    run = e.get("solver_run") if name == "prop1" else None
    if run:
        sol = run.get("solver", {})
        txt = f"    {sol.get('solver')} says {sol.get('raw_status')}"
        if run.get("lambda_min_P1") is not None:
            txt += f"; lambda_min(P1) = {run['lambda_min_P1']:.3g} (margin {run.get('P1_margin'):g})"
        if run.get("witness_value") is not None:
            txt += f"; rho^T Psi1 rho = {run['witness_value']:.3g} > 0 at its point"
        out.append(txt)
        for para in textwrap.wrap("rejected: " + str(run.get("why_rejected", "")), 92):
            out.append(f"    {para}")
    entry = e.get("entry") if name == "ellipsoid" else None
    if entry and "V0" in entry:
        out.append(f"    from x0: V0 = {entry['V0']:.4g}, V <= {entry['level']:g} after "
                   f"T_entry = {_fmt(entry['T_entry'])} s")
    elif entry:                                   # gsta / region forms: no entry time is claimed
        for para in textwrap.wrap("from x0: " + str(entry.get("note", "")), 92):
            out.append(f"    {para}")
    return out


def _key_numbers(name: str, r) -> str:
    e = r.evidence
    if name == "ellipsoid" and "bounds" in e:
        b = e["bounds"]
        txt = (f"||S|| <= {_fmt(b.get('S_norm'))} ({b.get('S_bound_kind')}), ||Z|| <= {_fmt(b.get('Z_norm'))}, "
               f"alpha1 {_fmt(e.get('alpha1'))}, alpha2 {_fmt(e.get('alpha2'))}")
        if "S_over_floor" in b:
            txt += (f"; within {b['S_over_floor']:.3g}x / {b['Z_over_floor']:.3g}x of the proven floors "
                    f"||S|| >= {_fmt(b['S_floor'])}, ||Z|| >= {_fmt(b['Z_floor'])}")
        return txt
    if name == "finite-time" and e.get("T_bound") is not None:
        return f"from x0: S = 0 (and stays) after at most T = {_fmt(e['T_bound'])} s"
    nec = e.get("necessary_condition")
    if name == "finite-time" and isinstance(nec, dict) and not nec.get("holds", True):
        return f"k3 = {_fmt(nec.get('k3'))} < L_dot = {_fmt(nec.get('L_dot'))}: not finitely convergent"
    if name == "finite-time" and r.verdict.value == "certified" and e.get("eps") is not None:
        return f"decay rate eps = {_fmt(e['eps'])} (give --x0 for the settling-time bound T)"
    if name == "prop1" and "witness" in e:
        return f"witness v = ({', '.join(abbreviate(x) for x in e['witness']['v'])}), A1 v = 0 exactly"
    if r.verdict.value in ("unknown", "error"):
        return _first_clause(r.reason)
    return ""


def _first_clause(reason: str, width: int = 80) -> str:
    """The reason's first clause, for the verdict line (the whole reason follows below it)."""
    text = reason.removeprefix("Not certified: ").split(";")[0].strip().rstrip(".")
    return text if len(text) <= width else text[:width - 3].rstrip() + "..."
