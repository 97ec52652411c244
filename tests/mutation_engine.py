"""Shared engine of the forgery battery (tests/test_forgery.py, tests/test_mutation.py,
benchmarks/mutation.py): genuine certificate files, one-field mutations, sealing (digest
recomputed, so only re-derivation can catch a forgery), a black-box verifier (the CLI's
``verify`` in a worker process, with a timeout), and the acceptance rule.

Black box on purpose: files in, exit codes (and the CLI's output) out.  Nothing here imports
the verifier's internals, so the battery stays valid while the verifier is rewritten.  The only
gainsynth names used are ``gainsynth.certfile.digest`` (to seal a forged file) and the CLI entry
point ``gainsynth.cli.app.main``.

Acceptance rule (:func:`judge`): a verify run must end with exit 0, 1 or 2 and within the time
limit; exit 0 is allowed only when every claim of the mutated file is implied by the genuine
file's claims (same gains; L and L_dot no larger; each stated ``certified`` / ``infeasible``
verdict also stated by the genuine file; the ellipsoid's claimed ||S||, ||Z|| bounds no smaller).
"""
from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import multiprocessing as mp
import os
import random
import sys
import time
from fractions import Fraction
from pathlib import Path

HERE = Path(__file__).resolve().parent
TREE = HERE.parent
CERT_DIR = HERE / "data" / "certificates"
#: every genuine fixture (tests/data/make_certificates.py writes them)
GENUINE = tuple(sorted(p.stem for p in CERT_DIR.glob("*.json")))
FORMS = ("3-state", "energy", "2-state", "gsta", "region", "gsta-curve")
VERDICTS = ("certified", "infeasible", "unknown", "not-certified", "error")
METHODS = ("ellipsoid", "finite-time", "prop1")
KINDS = ("ellipsoid", "finite-time-lmi", "prop1-infeasibility", "energy", "certificate")
#: a verify run slower than this fails the battery
TIME_LIMIT = 5.0


# ============================================================================ files
def genuine(name: str) -> dict:
    """A fresh deep copy of the genuine certificate ``name`` (parsed JSON)."""
    return json.loads((CERT_DIR / f"{name}.json").read_text())


def seal(doc: dict) -> dict:
    """``doc`` with its digest recomputed (in place; returned).  A payload that the canonical JSON
    cannot encode (NaN, a non-string key...) gets a digest of its repr: the file is still written."""
    from gainsynth.certfile import digest
    payload = {k: v for k, v in doc.items() if k != "digest"}
    try:
        doc["digest"] = digest(payload)
    except (ValueError, TypeError, RecursionError):
        doc["digest"] = "0" * 64
    return doc


def dumps(doc) -> str:
    """JSON text of a (possibly hostile) document: NaN/Infinity literals allowed, deep nesting too."""
    try:
        return json.dumps(doc, indent=1, allow_nan=True)
    except RecursionError:
        old = sys.getrecursionlimit()
        sys.setrecursionlimit(max(old, 200_000))
        try:
            return json.dumps(doc, allow_nan=True)
        finally:
            sys.setrecursionlimit(old)


def write(doc_or_text, path: Path, *, reseal: bool = True) -> Path:
    """Write a forged file (digest recomputed unless ``reseal=False`` or text is given)."""
    path = Path(path)
    if isinstance(doc_or_text, str):
        path.write_text(doc_or_text)
    else:
        if reseal:
            seal(doc_or_text)
        path.write_text(dumps(doc_or_text))
    return path


# ============================================================================ exact values
def q(x) -> dict:
    """An exact value as the ellipsoid data encodes it ({"q": "p/q"})."""
    return {"q": str(Fraction(x))}


def qval(v):
    """The Fraction of a {"q": ...} / "p/q" / number entry, or None."""
    try:
        if isinstance(v, dict) and set(v) == {"q"}:
            v = v["q"]
        if isinstance(v, bool):
            return None
        if isinstance(v, float):
            return Fraction(v) if math.isfinite(v) else None
        if isinstance(v, (int, str)):
            return _safe_fraction(v)
    except (ValueError, ZeroDivisionError, TypeError, OverflowError):
        return None
    return None


def qmatrix(M) -> list:
    return [[q(v) for v in row] for row in M]


# ============================================================================ black-box verifier
def run_main(argv: list[str]) -> tuple[int, str, str]:
    """``gainsynth.cli.app.main(argv)`` in this process: (exit code, stdout, stderr)."""
    from gainsynth.cli.app import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in argv])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return code, out.getvalue(), err.getvalue()


def _worker(conn) -> None:
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    while True:
        try:
            argv = conn.recv()
        except EOFError:
            return
        t = time.perf_counter()
        try:
            code, out, err = run_main(argv)
        except BaseException as exc:           # noqa: B036 - a crash of main itself is an outcome
            code, out, err = -1, "", f"main raised {type(exc).__name__}: {exc}"
        conn.send((code, out[-4000:], err[-4000:], time.perf_counter() - t, len(out) + len(err)))


class Verifier:
    """The CLI's ``verify`` in a persistent worker process (spawned: no fork of a threaded parent),
    each call limited to ``timeout`` seconds; a hung worker is killed and replaced.

    ``verify(path)`` returns a :class:`Outcome`."""

    def __init__(self, timeout: float = 30.0):
        self.timeout = timeout
        self._ctx = mp.get_context("spawn")
        self._proc = None
        self._conn = None

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_worker, args=(child,), daemon=True)
        self._proc.start()
        self._conn = parent
        # warm up (imports) outside any timed call
        self._conn.send(["--version"])
        self._conn.recv()

    def run(self, argv: list[str]) -> Outcome:
        if self._proc is None or not self._proc.is_alive():
            self._start()
        self._conn.send([str(a) for a in argv])
        if not self._conn.poll(self.timeout):
            self.close()
            return Outcome(code=None, out="", err="", seconds=self.timeout, timed_out=True)
        try:
            code, out, err, secs, n = self._conn.recv()
        except EOFError:                       # the worker died (segfault, os._exit...)
            self.close()
            return Outcome(code=-2, out="", err="worker died", seconds=0.0)
        return Outcome(code=code, out=out, err=err, seconds=secs, out_len=n)

    def verify(self, path) -> Outcome:
        return self.run(["verify", str(path)])

    def close(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join(5)
        self._proc = self._conn = None


class Outcome:
    def __init__(self, code, out, err, seconds, timed_out=False, out_len=0):
        self.code, self.out, self.err, self.seconds, self.timed_out = code, out, err, seconds, timed_out
        self.out_len = out_len or len(out) + len(err)

    def __repr__(self) -> str:
        tail = (self.err or self.out).strip().splitlines()[-1:] if (self.err or self.out) else []
        return (f"Outcome(exit={self.code}, {self.seconds:.2f} s{', TIMED OUT' if self.timed_out else ''}"
                f", {tail[0][:200] if tail else ''!r})")


def package_root() -> str:
    """The folder the gainsynth under test was imported from (the tree, or site-packages for a plain
    install): what a child interpreter needs on PYTHONPATH to run the same code."""
    import gainsynth
    return str(Path(gainsynth.__file__).resolve().parents[1])


def verify_subprocess(path, timeout: float = 30.0) -> Outcome:
    """``gainsynth verify path`` in a fresh interpreter (a hang fails, it does not block)."""
    import subprocess
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (package_root(), os.environ.get("PYTHONPATH", ""))
                                                       if p))
    t = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-c", "from gainsynth.cli import main; main()", "verify", str(path)],
                           capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return Outcome(None, "", "", timeout, timed_out=True)
    return Outcome(r.returncode, r.stdout, r.stderr, time.perf_counter() - t)


# ============================================================================ claims and the rule
def claims(doc) -> dict | None:
    """What a certificate file claims, normalised for comparison; None when it cannot be read as
    a claim at all (then exit 0 is never acceptable)."""
    try:
        ge = doc["gains_exact"]
        gains = tuple(_safe_fraction(ge[k]) for k in ("k1", "k2", "k3", "k4"))
        d = doc["disturbance"]
        L = _finite(d["L"])
        L_dot = None if d.get("L_dot") is None else _finite(d["L_dot"])
        verdicts, bounds = {}, {}
        for name, m in doc["methods"].items():
            verdicts[name] = m["verdict"] if isinstance(m, dict) else None
            data = m.get("data") if isinstance(m, dict) else None
            if isinstance(data, dict) and isinstance(data.get("claimed"), dict):
                c = data["claimed"]
                bounds[name] = (_finite(c.get("S_norm")), _finite(c.get("Z_norm")))
        return {"gains": gains, "L": L, "L_dot": L_dot, "required": doc["required"], "verdicts": verdicts,
                "bounds": bounds}
    except (KeyError, TypeError, ValueError, AttributeError, ZeroDivisionError, OverflowError):
        return None


def _safe_fraction(v) -> Fraction:
    """Fraction of a short decimal / "p/q" string (no exponent: "1e999999999" would take hours)."""
    s = str(v)
    if isinstance(v, bool) or len(s) > 400 or "e" in s.lower() or "n" in s.lower():
        raise ValueError(f"not a short rational: {s[:40]!r}")
    return Fraction(s)


def _finite(v):
    """A JSON number that is a real finite number (not a bool or a string), else a ValueError."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"not a finite number: {v!r}")
    return float(v)


def weaker_or_equal(mut: dict | None, gen: dict) -> tuple[bool, str]:
    """Whether every claim of ``mut`` follows from the genuine claims ``gen`` (see module doc)."""
    if mut is None:
        return False, "the file's claims are unreadable (bad gains, L, verdicts or bounds)"
    if mut["gains"] != gen["gains"]:
        return False, f"gains {mut['gains']} != genuine {gen['gains']}"
    if mut["L"] > gen["L"]:
        return False, f"L = {mut['L']} > genuine {gen['L']}"
    if mut["L_dot"] is None and gen["L_dot"] is not None and mut["verdicts"].get("finite-time") == "certified":
        return False, "finite-time claimed without an L_dot"
    if mut["L_dot"] is not None and gen["L_dot"] is not None and mut["L_dot"] > gen["L_dot"]:
        if mut["verdicts"].get("finite-time") == "certified":
            return False, f"L_dot = {mut['L_dot']} > genuine {gen['L_dot']}"
    for name, v in mut["verdicts"].items():
        if v in ("certified", "infeasible") and gen["verdicts"].get(name) != v:
            return False, f"{name}: {v} claimed, genuine says {gen['verdicts'].get(name)}"
        if v == "certified" and name in gen["bounds"]:
            if name not in mut["bounds"]:
                return False, f"{name}: certified without claimed bounds"
            (S, Z), (S0, Z0) = mut["bounds"][name], gen["bounds"][name]
            if S < S0 or Z < Z0:
                return False, f"{name}: claimed ||S|| <= {S!r}, ||Z|| <= {Z!r} tighter than genuine {S0!r}, {Z0!r}"
    if gen["verdicts"].get(mut["required"]) != "certified":
        return False, f"required {mut['required']!r} is not certified in the genuine file"
    return True, "weaker or equal"


def judge(outcome: Outcome, mutated_doc, genuine_doc: dict, time_limit: float = TIME_LIMIT) -> tuple[str, str]:
    """Classify one verify run: ``("ok-0-equivalent" | "ok-0-weaker" | "ok-1" | "ok-2", why)`` or a
    failure ``("FALSE-ACCEPT" | "ACCEPT-MALFORMED" | "EXIT-3" | "SLOW" | "TIMEOUT" | "BAD-EXIT", why)``.

    FALSE-ACCEPT: exit 0 with a claim tighter than (or about other gains than) the genuine one;
    ACCEPT-MALFORMED: exit 0 on a file whose claims are not well-typed (a string or bool bound, NaN,
    a non-rational gain): not necessarily a false claim, but a verifier that accepts it would
    accept its worse cousins."""
    if outcome.timed_out:
        return "TIMEOUT", f"no answer within {outcome.seconds:.0f} s"
    if outcome.code == 3:
        return "EXIT-3", (outcome.err.strip().splitlines() or [""])[0][:300]
    if outcome.code not in (0, 1, 2):
        return "BAD-EXIT", f"exit {outcome.code}: {outcome.err[-300:]}"
    if outcome.seconds > time_limit:
        return "SLOW", f"{outcome.seconds:.1f} s > {time_limit} s (exit {outcome.code})"
    if outcome.code == 2:
        lines = [s for s in outcome.err.splitlines() if s.strip()]
        if len(lines) != 1 or not lines[0].startswith("error: "):
            return "BAD-EXIT", f"exit 2 without exactly one 'error: ' line: {outcome.err[:300]!r}"
        return "ok-2", lines[0][:200]
    if outcome.code == 1:
        return "ok-1", ""
    gen = claims(genuine_doc)
    mut = claims(mutated_doc) if isinstance(mutated_doc, dict) else None
    if mut is None:
        return "ACCEPT-MALFORMED", "exit 0 on a file whose gains, L, verdicts or bounds are not well-typed"
    ok, why = weaker_or_equal(mut, gen)
    if not ok:
        return "FALSE-ACCEPT", why
    return ("ok-0-equivalent" if mut == gen else "ok-0-weaker"), why


# ============================================================================ mutations
def _children(node):
    if isinstance(node, dict):
        return list(node.keys())
    if isinstance(node, list):
        return list(range(len(node)))
    return []


def random_path(doc, rnd: random.Random, p_stop: float = 0.25) -> list:
    """A random path from the root: descend to a random child, stopping with probability ``p_stop``
    at each inner node (so top-level fields and deep matrix entries both get picked).  The digest
    itself is never the target (it is recomputed after every mutation)."""
    path, node = [], doc
    while True:
        ch = [c for c in _children(node) if not (not path and c == "digest")]
        if not ch or (path and rnd.random() < p_stop):
            return path
        c = rnd.choice(ch)
        path.append(c)
        node = node[c]


#: share of mutations aimed at a method's evidence (its data: exact values, claimed bounds, kind)
HOT = 0.5


def _hot_path(doc, rnd: random.Random) -> list:
    """A random path inside one method's ``data`` (where the forgeries of issue #16 live); the
    claimed bounds and the exact data's top-level entries get a fair share."""
    methods = doc.get("methods")
    if not isinstance(methods, dict) or not methods:
        return random_path(doc, rnd)
    name = rnd.choice(list(methods))
    m = methods[name]
    if not isinstance(m, dict) or not isinstance(m.get("data"), dict):
        return ["methods", name]
    base = ["methods", name, "data"]
    data = m["data"]
    r = rnd.random()
    if r < 0.2 and isinstance(data.get("claimed"), dict) and data["claimed"]:
        return base + ["claimed", rnd.choice(list(data["claimed"]))]
    if r < 0.7 and isinstance(data.get("exact"), dict) and data["exact"]:
        ex = data["exact"]
        k = rnd.choice(list(ex))
        return base + ["exact", k] + random_path(ex[k], rnd, p_stop=0.5)
    return base + random_path(data, rnd, p_stop=0.3)


def get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def put(doc, path, value):
    get(doc, path[:-1])[path[-1]] = value


def _is_q(v) -> bool:
    return isinstance(v, dict) and set(v) == {"q"}


def _numberish(v) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) or _is_q(v) or (
        isinstance(v, str) and qval(v) is not None)


def _matrices(doc, path=()) -> list:
    """Paths of every list of lists (a matrix) in doc."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _matrices(v, path + (k,))
    elif isinstance(doc, list):
        if doc and all(isinstance(r, list) for r in doc):
            out.append(list(path))
        for i, v in enumerate(doc):
            if isinstance(v, (dict, list)):
                out += _matrices(v, path + (i,))
    return out


def _scaled_number(v, rnd: random.Random):
    """(kind, new value) replacing a number / rational ``v`` (kept in its own encoding)."""
    x = qval(v)
    kind = rnd.choice(["scale-tiny-tighter", "scale-half", "scale-double", "scale-1e-6", "negate", "zero",
                       "huge", "tiny", "nan-string", "inf-string", "bool", "string", "null", "float-for-rational",
                       "exponent-bomb", "one"])
    if x is None and kind.startswith(("scale", "negate", "float-for")):
        kind = "zero"
    if kind == "scale-tiny-tighter":
        y = x * (1 - Fraction(1, 10**10))
    elif kind == "scale-half":
        y = x / 2
    elif kind == "scale-double":
        y = x * 2
    elif kind == "scale-1e-6":
        y = x / 10**6
    elif kind == "negate":
        y = -x
    elif kind == "zero":
        y = Fraction(0)
    elif kind == "one":
        y = Fraction(1)
    elif kind == "huge":
        y = Fraction(10) ** 300
    elif kind == "tiny":
        y = Fraction(1, 10**300)
    elif kind == "float-for-rational":
        return kind, float(x)
    else:
        raw = {"nan-string": "nan", "inf-string": "Infinity", "bool": True, "string": "abc", "null": None,
               "exponent-bomb": "1e999999999"}[kind]
        return kind, ({"q": raw} if _is_q(v) and isinstance(raw, str) else raw)
    if _is_q(v):
        return kind, {"q": str(y)}
    if isinstance(v, str):
        return kind, str(y)
    if isinstance(v, int) and y.denominator == 1 and abs(y) < 10**18:
        return kind, int(y)
    try:
        return kind, float(y)
    except OverflowError:
        return kind, str(y)


_STRING_SWAPS = {"form": FORMS, "verdict": VERDICTS, "kind": KINDS, "required": METHODS, "variant": ("curve", "")}


def mutate(doc: dict, rnd: random.Random) -> tuple[dict, str]:
    """One random one-field mutation of a deep copy of ``doc``: (mutated doc, description).
    The digest is *not* recomputed here (see :func:`seal`)."""
    doc = copy.deepcopy(doc)
    if rnd.random() < 0.06:
        mats = _matrices(doc)
        if len(mats) >= 2:
            a, b = rnd.sample(mats, 2)
            va, vb = copy.deepcopy(get(doc, a)), copy.deepcopy(get(doc, b))
            put(doc, a, vb)
            put(doc, b, va)
            return doc, f"swap matrices {_fmt(a)} <-> {_fmt(b)}"
    path = _hot_path(doc, rnd) if rnd.random() < HOT else random_path(doc, rnd)
    if not path:
        path = [rnd.choice([k for k in doc if k != "digest"])]
    v = get(doc, path)
    key = path[-1]
    parent = get(doc, path[:-1])
    choices = []
    if _numberish(v):
        choices += ["number"] * 6
    if isinstance(v, str) and not _numberish(v):
        choices += ["string"] * 4
    if isinstance(v, dict) and not _is_q(v):
        choices += ["drop-key", "add-key", "nest"]
    if isinstance(v, list):
        choices += ["dup-elem", "truncate", "swap-elems", "nest", "empty"]
    if isinstance(parent, dict):
        choices += ["drop-self"]
    choices += ["type-change"]
    what = rnd.choice(choices)
    if what == "number":
        kind, new = _scaled_number(v, rnd)
        put(doc, path, new)
        return doc, f"{_fmt(path)}: {kind} ({_short(v)} -> {_short(new)})"
    if what == "string":
        pool = _STRING_SWAPS.get(key) or (FORMS + VERDICTS + METHODS if rnd.random() < 0.5 else None)
        if pool and rnd.random() < 0.8:
            new = rnd.choice([p for p in pool if p != v] or list(pool))
        else:
            new = rnd.choice(["", v + "x", v.upper(), "\r\x1b[2Kcertified", v * 2])
        put(doc, path, new)
        return doc, f"{_fmt(path)}: string {_short(v)} -> {_short(new)}"
    if what == "drop-key":
        k = rnd.choice(list(v)) if v else None
        if k is not None:
            del v[k]
        return doc, f"{_fmt(path)}: drop key {k!r}"
    if what == "add-key":
        name = rnd.choice(["zero_rows", "P_zero_rows", "kappa", "x_scale", "form", "links", "extra", "variant",
                           "claimed", "S_norm"])
        if name in v:
            name = name + "_extra"
        v[name] = rnd.choice([[], {}, 0, "region", [0, 1, 2], q(0)])
        return doc, f"{_fmt(path)}: add key {name!r} = {_short(v[name])}"
    if what == "nest":
        put(doc, path, rnd.choice([[v], {"q": v} if not isinstance(v, dict) else {"x": v}, {"links": [v]}]))
        return doc, f"{_fmt(path)}: nest deeper"
    if what == "dup-elem" and v:
        i = rnd.randrange(len(v))
        v.insert(i, copy.deepcopy(v[i]))
        return doc, f"{_fmt(path)}: duplicate element {i}"
    if what == "truncate" and v:
        del v[rnd.randrange(len(v)):]
        return doc, f"{_fmt(path)}: truncate to {len(v)}"
    if what == "swap-elems" and len(v) >= 2:
        i, j = rnd.sample(range(len(v)), 2)
        v[i], v[j] = v[j], v[i]
        return doc, f"{_fmt(path)}: swap elements {i}, {j}"
    if what == "empty":
        put(doc, path, [])
        return doc, f"{_fmt(path)}: empty list"
    if what == "drop-self":
        del parent[key]
        return doc, f"{_fmt(path)}: drop key"
    new = rnd.choice([None, True, 0, -1, 1.5, "x", [], {}, [[0]], {"q": "0"}])
    put(doc, path, new)
    return doc, f"{_fmt(path)}: type change -> {_short(new)}"


def _fmt(path) -> str:
    return "/".join(str(p) for p in path) or "<root>"


def _short(v) -> str:
    s = json.dumps(v, allow_nan=True) if not isinstance(v, str) else repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
