"""Certificate files: everything needed to re-check a verdict without any solver.

Format (JSON)::

    {"format": "gainsynth-certificate/1", "tool": {...}, "gains": {...},
     "gains_exact": {"k1": "30", ...}, "disturbance": {...},
     "methods": {name: {"verdict": ..., "data": {... exact rationals as "p/q" strings ...}}},
     "digest": "sha256 of the canonical JSON of everything above"}

``verify_file`` re-checks each method's data with that family's exact
checker (``verify_data``) and checks the digest, so an edited file fails
even where the edit happens to leave a valid certificate.
"""
from __future__ import annotations

import hashlib
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

from gainsynth import __version__
from gainsynth.errors import BadInputError
from gainsynth.gains import Disturbance, Gains

FORMAT = "gainsynth-certificate/1"


def _canonical(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def digest(payload: dict) -> str:
    return hashlib.sha256(_canonical(payload)).hexdigest()


def certificate_payload(report) -> dict:
    """Build the file content (without digest) from a CertifyReport."""
    from gainsynth.certify import family
    methods = {}
    for name, res in report.results.items():
        fam = family(name)
        data_fn = getattr(fam, "certificate_data", None)
        data = data_fn(res, report.gains, report.disturbance) if data_fn else None
        methods[name] = {"verdict": res.verdict.value, "reason": res.reason, "data": data}
    g = report.gains
    return {
        "format": FORMAT,
        "tool": {"name": "gainsynth", "version": __version__},
        "gains": g.to_json(),
        "gains_exact": {k: str(q) for k, q in zip(("k1", "k2", "k3", "k4"), g.as_fractions())},
        "disturbance": {"L": report.disturbance.L, "L_dot": report.disturbance.L_dot},
        "required": report.required,
        "methods": methods,
    }


def save_certificate(report, path: Path) -> dict:
    payload = certificate_payload(report)
    doc = dict(payload, digest=digest(payload))
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    tmp.replace(path)
    return doc


def load_certificate(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise BadInputError(f"certificate file {path} does not exist")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise BadInputError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise BadInputError(f"{path}: not a gainsynth certificate (format must be {FORMAT!r})")
    for field in ("gains_exact", "disturbance", "methods", "digest"):
        if field not in doc:
            raise BadInputError(f"{path}: missing field {field!r}")
    return doc


def verify_file(path: Path) -> dict:
    """Re-check a certificate file; returns a JSON-ready summary with ``passed``."""
    from gainsynth.certify import family
    doc = load_certificate(path)
    payload = {k: v for k, v in doc.items() if k != "digest"}
    out: dict[str, Any] = {"file": str(path), "methods": {}, "problems": []}
    if digest(payload) != doc["digest"]:
        out["problems"].append("digest mismatch: the file was modified after it was written")
    try:
        kq = tuple(Fraction(doc["gains_exact"][k]) for k in ("k1", "k2", "k3", "k4"))
        gains = Gains(*(float(q) for q in kq))
        dist = Disturbance(L=float(doc["disturbance"]["L"]), L_dot=doc["disturbance"].get("L_dot"))
    except (KeyError, ValueError, ZeroDivisionError, TypeError) as exc:
        raise BadInputError(f"{path}: bad gains or disturbance ({exc})") from None
    for name, m in doc["methods"].items():
        fam = family(name)
        check = getattr(fam, "verify_data", None)
        if m.get("data") is None or check is None:
            out["methods"][name] = {"verdict": m.get("verdict"), "checked": False,
                                    "detail": "no re-checkable data for this verdict"}
            continue
        ok, detail = check(m["data"], gains, dist, claimed=m.get("verdict"))
        out["methods"][name] = {"verdict": m.get("verdict"), "checked": True, "passed": ok, "detail": detail}
        if not ok:
            out["problems"].append(f"{name}: {detail}")
    checked = [m for m in out["methods"].values() if m.get("checked")]
    if not checked:
        out["problems"].append("nothing in the file could be re-checked")
    out["passed"] = not out["problems"]
    return out
