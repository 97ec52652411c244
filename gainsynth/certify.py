"""Run certificate families on one gain set and bundle the verdicts.

``certify`` is the library entry point behind ``gainsynth certify``.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Sequence

from gainsynth import __version__
from gainsynth.errors import BadInputError
from gainsynth.families.base import CertificateFamily, MethodResult, Verdict
from gainsynth.gains import Disturbance, Gains

#: Registered families: method name -> "module:Class" (imported on first use).
FAMILIES = {
    "prop1": "gainsynth.families.prop1:Prop1Family",
    "ellipsoid": "gainsynth.families.ellipsoid:EllipsoidFamily",
    "finite-time": "gainsynth.families.finite_time:FiniteTimeFamily",
}
#: Order of ``--method all``.
ALL_METHODS = ("ellipsoid", "finite-time", "prop1")
DEFAULT_REQUIRE = "ellipsoid"


def family(name: str) -> CertificateFamily:
    """The family registered as ``name`` (raises BadInputError for unknown names)."""
    try:
        target = FAMILIES[name]
    except KeyError:
        raise BadInputError(f"unknown method {name!r}; choose from {', '.join(FAMILIES)} or all") from None
    mod, cls = target.split(":")
    return getattr(importlib.import_module(mod), cls)()


def resolve_methods(methods: Sequence[str] | str) -> tuple[str, ...]:
    if isinstance(methods, str):
        methods = [methods]
    out: list[str] = []
    for m in methods:
        for part in str(m).split(","):
            part = part.strip().lower().replace("_", "-")
            if not part:
                continue
            names = ALL_METHODS if part == "all" else (part,)
            for n in names:
                if n not in FAMILIES:
                    raise BadInputError(f"unknown method {part!r}; choose from {', '.join(FAMILIES)} or all")
                if n not in out:
                    out.append(n)
    if not out:
        raise BadInputError("no method selected")
    return tuple(out)


def resolve_require(names: Sequence[str], require: str | None) -> str:
    """The method deciding pass/fail: ``require``, else ellipsoid if run, else the first."""
    if require is None:
        return DEFAULT_REQUIRE if DEFAULT_REQUIRE in names else names[0]
    require = resolve_methods(require)[0]
    if require not in names:
        raise BadInputError(f"--require {require} is not among the methods run ({', '.join(names)})")
    return require


def json_key(method: str) -> str:
    return method.replace("-", "_")


@dataclass
class CertifyReport:
    """Verdicts of several families on one gain set."""

    gains: Gains
    disturbance: Disturbance
    results: dict[str, MethodResult]
    required: str
    cross_check: Any = None
    options: dict = field(default_factory=dict)

    @property
    def required_result(self) -> MethodResult:
        return self.results[self.required]

    @property
    def passed(self) -> bool:
        """True when the required method certified (and no cross-check violation)."""
        ok = self.required_result.verdict is Verdict.CERTIFIED
        if self.cross_check is not None and getattr(self.cross_check, "violations", None):
            ok = False
        return ok

    def to_json(self) -> dict:
        methods = {}
        for name, r in self.results.items():
            d = {"verdict": r.verdict.value, "reason": r.reason, "evidence": r.evidence}
            for k, v in r.evidence.items():
                d.setdefault(k, v)
            methods[json_key(name)] = d
        out = {"gains": self.gains.to_json(), "disturbance": self.disturbance.to_json(),
               "methods": methods, "required": self.required, "passed": self.passed,
               "tool": {"name": "gainsynth", "version": __version__}}
        if self.options:
            out["options"] = self.options
        if self.cross_check is not None:
            out["cross_check"] = self.cross_check.to_json()
        return out


def certify(gains: Gains, disturbance: Disturbance | None = None, *,
            methods: Sequence[str] | str = "all", require: str | None = None,
            options: dict | None = None, cross_check: bool = False) -> CertifyReport:
    """Run ``methods`` on ``gains``; ``require`` names the method that decides ``passed``.

    ``options`` is passed to every family (each takes what it knows).  With
    ``cross_check=True`` the ellipsoid certificate, if any, is attacked by the
    adversarial simulator and violations make the report fail.
    """
    disturbance = disturbance or Disturbance.with_defaults()
    names = resolve_methods(methods)
    require = resolve_require(names, require)
    opts = dict(options or {})
    results = {n: family(n).certify(gains, disturbance, **opts) for n in names}
    if "ellipsoid" in results:
        add_floors(results["ellipsoid"], gains, disturbance)
    report = CertifyReport(gains, disturbance, results, require, options=_jsonable(opts))
    if cross_check:
        report.cross_check = run_cross_check(gains, results)
    return report


def add_floors(result: MethodResult, gains: Gains, disturbance: Disturbance) -> None:
    """Attach the proven floors (no certificate can go below) and certified/floor ratios."""
    from gainsynth.floors import proven_floor_S, proven_floor_Z
    b = result.evidence.get("bounds")
    if not result.certified or not isinstance(b, dict):
        return
    fS = proven_floor_S(disturbance.L, *gains.as_tuple())
    fZ = proven_floor_Z(disturbance.L)
    b["S_floor"], b["Z_floor"] = fS, fZ
    if fS > 0 and b.get("S_norm") is not None:
        b["S_over_floor"] = b["S_norm"] / fS
    if b.get("Z_norm") is not None:
        b["Z_over_floor"] = b["Z_norm"] / fZ


def run_cross_check(gains: Gains, results: dict[str, MethodResult]):
    """Quick adversarial simulation against every certified bound (or None)."""
    cert = results.get("ellipsoid")
    if cert is None or not cert.certified or cert.certificate is None:
        return None
    from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check
    return cross_check(gains, CertifiedBounds(**cert.certificate.bounds_for_crosscheck()), quick=True)


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (int, float, str, bool)) or v is None:
            out[k] = v
        elif isinstance(v, (list, tuple)):
            out[k] = [float(x) for x in v]
    return out
