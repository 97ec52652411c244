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
        for para in textwrap.wrap(r.reason, 96):
            lines.append(f"    {para}")
    cc = report.cross_check
    if cc is not None:
        j = cc.to_json()
        lines.append(f" cross-check  {j.get('runs')} runs, worst ||S|| {_fmt(j['worst'].get('S_norm'))}, "
                     f"||Z|| {_fmt(j['worst'].get('Z_norm'))}; certified/simulated "
                     f"S {_fmt(j['ratio'].get('S_norm'))}, Z {_fmt(j['ratio'].get('Z_norm'))}; "
                     f"violations {len(j.get('violations', []))}")
        for v in j.get("violations", [])[:5]:
            lines.append(f"    VIOLATION: {v}")
    lines.append(f"(* = required method; exit {'0' if report.passed else '1'})")
    return "\n".join(lines)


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
        return f"T <= {_fmt(e['T_bound'])} s"
    if name == "prop1" and "witness" in e:
        return f"witness v = ({', '.join(e['witness']['v'])}), A1 v = 0 exactly"
    return ""
