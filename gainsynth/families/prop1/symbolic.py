"""Proposition 1 for symbolic gains (SymPy): its LMIs, the facial-reduction proof, and a cache.

The symbolic system (Psi1..Psi5 over the decomposition of :mod:`gainsynth.symbolic`) and its
facial reduction (:func:`gainsynth.structural.facial_reduction`) do not depend on the gains, so
the proof is derived once and kept on disk (``cache_dir()/prop1-structural-<key>.json``).  The key
is a SHA-256 of the source of every module the proof is derived from and of the SymPy version,
so an edit of any of them derives it again; the file also carries a SHA-256 of its own content,
and a file that does not parse, does not match its key or its checksum, or has the wrong shape
is ignored and rewritten.  SymPy is imported only when the proof is derived.

The cached proof is the *text* of the symbolic proof.  The family's verdict never rests on it
alone: :func:`gainsynth.families.prop1.lmi.exact_structural_check` re-does the facial reduction
for the gain set at hand in exact arithmetic, and the witness is re-checked exactly too.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
from importlib import metadata
from pathlib import Path

from gainsynth._io import atomic_write
from gainsynth._paths import cache_dir
from gainsynth.errors import BadInputError
from gainsynth.structural import Deduction, StructuralResult

__all__ = ["symbolic_system", "derive_structural_proof", "structural_proof", "witness_identity",
           "proof_cache_key", "proof_cache_file"]

#: Modules the symbolic proof is derived from (their source is hashed into the cache key).
_SOURCE_MODULES = ("gainsynth.families.prop1.symbolic", "gainsynth.families.prop1.lmi", "gainsynth.structural",
                   "gainsynth.symbolic", "gainsynth.patterns", "gainsynth.closed_loop")
_FORMAT = 1


def _row_labels(m: int = 4) -> list[str]:
    from gainsynth.families.prop1.lmi import BLOCK_NAMES
    return [f"{b}{i + 1}" for b in BLOCK_NAMES for i in range(m)]


@functools.cache
def symbolic_system():
    """Symbolic Psi1..Psi5 (reduced), P1 > 0, variables, readable names and parameters."""
    import sympy as sp

    from gainsynth import symbolic
    from gainsynth.families.prop1.lmi import descriptor_lmi
    from gainsynth.structural import Constraint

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


def derive_structural_proof() -> StructuralResult:
    """Facial reduction of Proposition 1 for symbolic gains (k1, k3 > 0; k2, k4 >= 0), by SymPy."""
    from gainsynth.structural import facial_reduction
    cons, variables, names, params = symbolic_system()
    g, b, Lw, k1, _k2, k3, _k4 = params
    # Only k1, k3 (and gamma, beta, L_w) are safe pivots: k2 = k4 = 0 is admissible.
    return facial_reduction(cons, variables, positive=[g, b, Lw, k1, k3], var_names=names)


# ---- the on-disk cache of the symbolic proof --------------------------------------

@functools.cache
def proof_cache_key() -> str:
    """SHA-256 of the sources the proof is derived from, the SymPy version and the file format."""
    h = hashlib.sha256(f"prop1-structural format {_FORMAT}\n".encode())
    for name in _SOURCE_MODULES:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        h.update(name.encode())
        try:
            h.update(Path(origin).read_bytes() if origin else b"<no source>")
        except OSError:
            h.update(b"<unreadable>")
    try:
        h.update(metadata.version("sympy").encode())
    except metadata.PackageNotFoundError:   # pragma: no cover - sympy is a dependency
        h.update(b"<no sympy>")
    return h.hexdigest()


def proof_cache_file() -> Path | None:
    """Where the proof for the current sources is cached (``None`` when caching is off)."""
    d = cache_dir()
    return None if d is None else d / f"prop1-structural-{proof_cache_key()[:32]}.json"


def _payload(result: StructuralResult) -> dict:
    return {"format": _FORMAT, "key": proof_cache_key(), "infeasible": bool(result.infeasible),
            "steps": [[s.constraint, s.row, s.text] for s in result.steps],
            "contradiction": result.contradiction}


def _checksum(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, ensure_ascii=False).encode()).hexdigest()


def _load(f: Path) -> StructuralResult | None:
    """The cached proof, or None if the file is missing, stale, damaged or malformed."""
    try:
        doc = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(doc, dict) or set(doc) != {"payload", "sha256"}:
        return None
    payload = doc["payload"]
    if not isinstance(payload, dict) or doc["sha256"] != _checksum(payload):
        return None
    if payload.get("format") != _FORMAT or payload.get("key") != proof_cache_key():
        return None
    steps, infeasible, contradiction = payload.get("steps"), payload.get("infeasible"), payload.get("contradiction")
    if not (isinstance(infeasible, bool) and isinstance(contradiction, str) and isinstance(steps, list)
            and all(isinstance(s, list) and len(s) == 3 and all(isinstance(x, str) for x in s) for s in steps)):
        return None
    return StructuralResult(infeasible, [Deduction(*s) for s in steps], {}, contradiction)


def _save(f: Path, result: StructuralResult) -> None:
    payload = _payload(result)
    doc = {"payload": payload, "sha256": _checksum(payload)}
    try:
        f.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(f, json.dumps(doc, ensure_ascii=False, indent=1), fsync=False)
    except (OSError, BadInputError):
        pass                                        # a cache that cannot be written is no cache


@functools.cache
def structural_proof() -> StructuralResult:
    """The symbolic facial-reduction proof: from the on-disk cache if valid, else derived (and cached).

    A cached proof has no ``substitutions`` (only its steps and contradiction are kept); it is
    otherwise the result of :func:`derive_structural_proof` for the same sources.
    """
    f = proof_cache_file()
    if f is not None:
        cached = _load(f)
        if cached is not None:
            return cached
    result = derive_structural_proof()
    if f is not None:
        _save(f, result)
    return result


# ---- the witness identity for symbolic v, gains and P ------------------------------

@functools.cache
def witness_identity() -> bool:
    """Check once, for symbolic v, gains and P: rho^T Psi1 rho = gamma v^T P1 v + 2 v^T P2 A1 v.

    rho = [v; 0; 0].  With A1 v = 0 the form is gamma v^T P1 v, which is > 0 for every P1 > 0.
    (The certify path checks the same identity per gain set in exact arithmetic,
    :func:`gainsynth.families.prop1.lmi.witness_form_holds`; this is its symbolic form.)
    """
    import sympy as sp

    from gainsynth import symbolic
    cons, _variables, _names, params = symbolic_system()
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
