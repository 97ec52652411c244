"""Sweep certificate families over a grid of gains and disturbance bounds.

A sweep is described by a :class:`GridSpec`: one :class:`Axis` per quantity
(``k1 k2 k3 k4 L L_dot``), each a fixed number, a linear range ``a:b:n``, a
log range ``a:b:logn`` or an explicit list, plus the methods to run and their
options.  Points are the Cartesian product of the axes in that order
(row-major, the last axis fastest); a point's *index* is its position and its
*key* names the swept coordinates (``k1=5;k3=0.1``).

Results stream to ``OUT/results.jsonl``, one JSON object per line, appended
by the parent process only, each batch of complete lines with a single
``write()`` on an ``O_APPEND`` descriptor followed by ``fsync``.  A crash can
therefore leave at most a torn *last* line, which :func:`load_results`
detects and drops (``--resume`` truncates it away and recomputes that point).
``OUT/sweep.json`` holds the grid spec and its fingerprint; a resume against
a different grid is refused with the differing fields named.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import itertools
import json
import math
import os
import re
import sys
import threading
import time
import tomllib
import warnings
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

from gainsynth import __version__
from gainsynth.errors import BadInputError
from gainsynth.gains import PAPER_GAINS, PAPER_L, PAPER_L_DOT, nonnegative, positive

#: Sweepable quantities, in point order (row-major: the last one varies fastest).
DIMENSIONS = ("k1", "k2", "k3", "k4", "L", "L_dot")
GAIN_NAMES = DIMENSIONS[:4]
#: Value used for a dimension that is neither swept nor given.
DEFAULTS = dict(zip(GAIN_NAMES, PAPER_GAINS)) | {"L": PAPER_L, "L_dot": PAPER_L_DOT}
#: Quantities that must be > 0 (the others must be >= 0).
STRICTLY_POSITIVE = ("k1", "k3", "L", "L_dot")

RESULTS_FILE = "results.jsonl"
SPEC_FILE = "sweep.json"
LOCK_FILE = ".sweep.lock"
SPEC_FORMAT = "gainsynth-sweep/1"

#: Evidence sub-dictionaries whose scalar entries are flattened into a record.
_FLATTEN = ("bounds", "verification")
#: Longest string evidence value copied into a record.
_MAX_STR = 200


# ----------------------------------------------------------------------------- axes and grid
@dataclass(frozen=True)
class Axis:
    """Values of one swept (or fixed) quantity.

    Attributes
    ----------
    name : str
        One of :data:`DIMENSIONS`.
    values : tuple of float
        The values, in sweep order.
    kind : {"fixed", "linear", "log", "list"}
        How the values were specified (``log`` axes are drawn on log scales).
    spec : str
        The text the user wrote (``"5:50:10"``, ``"0.1:10:log8"``, ``"30"``).
    """

    name: str
    values: tuple[float, ...]
    kind: str
    spec: str

    @property
    def swept(self) -> bool:
        """True when the axis has more than one value."""
        return len(self.values) > 1

    @property
    def log_scale(self) -> bool:
        """True when plots should use a log axis for this quantity."""
        if self.kind == "log":
            return True
        if self.kind == "list" and len(self.values) > 2 and min(self.values) > 0:
            return max(self.values) / min(self.values) >= 100
        return False

    def to_json(self) -> dict:
        return {"spec": self.spec, "kind": self.kind, "values": list(self.values)}


def _number(name: str, text: str, what: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise BadInputError(f"{name}: {what} {text!r} is not a number") from None
    if not math.isfinite(v):
        raise BadInputError(f"{name}: {what} must be finite, got {text!r}")
    return v


def check_value(name: str, value: float) -> float:
    """Validate one value of quantity ``name`` (k1, k3, L, L_dot > 0; k2, k4 >= 0)."""
    return positive(name, value) if name in STRICTLY_POSITIVE else nonnegative(name, value)


def parse_axis(name: str, spec: Any) -> Axis:
    """Parse a range specification for quantity ``name``.

    Parameters
    ----------
    name : str
        One of :data:`DIMENSIONS`.
    spec : str, float, int or sequence of numbers
        ``"a:b:n"``: n >= 2 linearly spaced points from a to b (inclusive);
        ``"a:b:logn"``: n >= 2 log-spaced points (a, b > 0); a single number:
        fixed; ``"a,b,c"`` or a list: explicit values (distinct, increasing).

    Returns
    -------
    Axis

    Raises
    ------
    BadInputError
        Malformed text, an empty range (n < 2 or a == b), a reversed range
        (a > b), a log range touching 0, or a value outside the quantity's
        domain.
    """
    if name not in DIMENSIONS:
        raise BadInputError(f"unknown quantity {name!r}; expected one of {', '.join(DIMENSIONS)}")
    if isinstance(spec, bool):
        raise BadInputError(f"{name}: expected a number or a range, got {spec!r}")
    if isinstance(spec, (int, float)):
        v = check_value(name, spec)
        return Axis(name, (v,), "fixed", repr(float(v)))
    if isinstance(spec, (list, tuple)):
        return _list_axis(name, list(spec), ",".join(str(x) for x in spec))
    if not isinstance(spec, str):
        raise BadInputError(f"{name}: expected a number, a range a:b:n or a list, got {spec!r}")
    text = spec.strip()
    if not text:
        raise BadInputError(f"{name}: empty range")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise BadInputError(f"{name}: range {text!r} must be a:b:n or a:b:logn")
        a = _number(name, parts[0].strip(), "range start")
        b = _number(name, parts[1].strip(), "range end")
        count = parts[2].strip().lower()
        log = count.startswith("log")
        count = count[3:] if log else count
        if not re.fullmatch(r"\d+", count):
            raise BadInputError(f"{name}: point count {parts[2]!r} in {text!r} must be an integer n or logn")
        n = int(count)
        if n < 2:
            raise BadInputError(f"{name}: range {text!r} is empty: it needs n >= 2 points "
                                "(give a single number to fix the value)")
        if a == b:
            raise BadInputError(f"{name}: range {text!r} is empty: start equals end")
        if a > b:
            raise BadInputError(f"{name}: range {text!r} is reversed: start {a:g} > end {b:g}")
        if log:
            if a <= 0:
                raise BadInputError(f"{name}: log range {text!r} needs a start > 0")
            ratio = (b / a) ** (1.0 / (n - 1))
            values = [a * ratio**i for i in range(n)]
        else:
            step = (b - a) / (n - 1)
            values = [a + step * i for i in range(n)]
        values[0], values[-1] = a, b
        values = [_tidy(v) for v in values]
        for v in values:
            check_value(name, v)
        return Axis(name, tuple(values), "log" if log else "linear", text)
    if "," in text:
        return _list_axis(name, [p.strip() for p in text.split(",") if p.strip()], text)
    v = check_value(name, _number(name, text, "value"))
    return Axis(name, (v,), "fixed", text)


def _tidy(v: float) -> float:
    """Round away float noise from range arithmetic (12 significant digits)."""
    return float(f"{v:.12g}")


def _list_axis(name: str, items: list, text: str) -> Axis:
    if not items:
        raise BadInputError(f"{name}: empty list of values")
    values = []
    for x in items:
        if isinstance(x, bool) or not isinstance(x, (int, float, str)):
            raise BadInputError(f"{name}: list entry {x!r} is not a number")
        values.append(check_value(name, _number(name, x, "list entry") if isinstance(x, str) else x))
    if any(b <= a for a, b in zip(values, values[1:])):
        raise BadInputError(f"{name}: list {text!r} must be strictly increasing (no repeats)")
    return Axis(name, tuple(values), "fixed" if len(values) == 1 else "list", text)


@dataclass(frozen=True)
class Point:
    """One grid point: its index, key and the numbers it runs on."""

    index: int
    key: str
    values: dict

    @property
    def gains(self) -> tuple[float, float, float, float]:
        return tuple(self.values[n] for n in GAIN_NAMES)  # type: ignore[return-value]


@dataclass(frozen=True)
class GridSpec:
    """A sweep: axes for every quantity, the methods and the options.

    Use :meth:`build` to construct one from user input.
    """

    axes: tuple[Axis, ...]
    methods: tuple[str, ...]
    require: str
    options: dict = field(default_factory=dict)

    @classmethod
    def build(cls, ranges: dict[str, Any], methods: Sequence[str] | str = "all",
              require: str | None = None, options: dict | None = None) -> "GridSpec":
        """Grid from ``{quantity: spec}`` (missing quantities take the paper's values).

        Raises
        ------
        BadInputError
            Unknown quantity or method, or a malformed range.
        """
        from gainsynth.pipeline import resolve_methods, resolve_require

        for name in ranges:
            if name not in DIMENSIONS:
                raise BadInputError(f"unknown quantity {name!r}; expected one of {', '.join(DIMENSIONS)}")
        axes = []
        for name in DIMENSIONS:
            spec = ranges.get(name)
            if spec is None:
                axes.append(Axis(name, (DEFAULTS[name],), "fixed", "default"))
            else:
                axes.append(parse_axis(name, spec))
        names = resolve_methods(methods)
        require = resolve_require(names, require)
        return cls(tuple(axes), names, require, _plain(options or {}))

    # -- geometry
    @property
    def axis(self) -> dict[str, Axis]:
        return {a.name: a for a in self.axes}

    @property
    def swept(self) -> tuple[Axis, ...]:
        """The axes with more than one value (in point order)."""
        return tuple(a for a in self.axes if a.swept)

    @property
    def n_points(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    def point(self, index: int) -> Point:
        """The point at ``index`` (row-major over :data:`DIMENSIONS`)."""
        if not 0 <= index < self.n_points:
            raise IndexError(index)
        values, rest = {}, index
        for a in reversed(self.axes):
            rest, i = divmod(rest, len(a.values))
            values[a.name] = a.values[i]
        values = {n: values[n] for n in DIMENSIONS}
        return Point(index, point_key(values, [a.name for a in self.swept]), values)

    def points(self) -> Iterator[Point]:
        for i in range(self.n_points):
            yield self.point(i)

    # -- identity
    def to_json(self) -> dict:
        return {"axes": {a.name: a.to_json() for a in self.axes}, "methods": list(self.methods),
                "require": self.require, "options": self.options}

    @property
    def fingerprint(self) -> str:
        """SHA-256 of what determines the results: axis values, methods, options."""
        ident = {"axes": {a.name: [repr(float(v)) for v in a.values] for a in self.axes},
                 "methods": list(self.methods), "options": self.options}
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()

    @classmethod
    def from_json(cls, d: dict) -> "GridSpec":
        """Inverse of :meth:`to_json` (as stored in ``sweep.json``)."""
        try:
            axes = tuple(Axis(n, tuple(float(v) for v in d["axes"][n]["values"]), d["axes"][n]["kind"],
                              d["axes"][n]["spec"]) for n in DIMENSIONS)
            return cls(axes, tuple(d["methods"]), d["require"], dict(d.get("options", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInputError(f"{SPEC_FILE} is malformed ({exc!s}); it was not written by gainsynth sweep") from None

    def differences(self, other: "GridSpec") -> list[str]:
        """Human-readable differences ``self`` (stored) vs ``other`` (requested)."""
        out = []
        for a, b in zip(self.axes, other.axes):
            if [repr(v) for v in a.values] != [repr(v) for v in b.values]:
                out.append(f"{a.name} is {_describe(a)} there but {_describe(b)} here")
        if self.methods != other.methods:
            out.append(f"methods are {','.join(self.methods)} there but {','.join(other.methods)} here")
        if self.options != other.options:
            keys = sorted(set(self.options) | set(other.options))
            diff = [k for k in keys if self.options.get(k) != other.options.get(k)]
            out.append("options differ (" + ", ".join(
                f"{k}: {self.options.get(k)!r} there, {other.options.get(k)!r} here" for k in diff) + ")")
        return out


def _describe(a: Axis) -> str:
    if len(a.values) == 1:
        return f"{a.values[0]:g}"
    return f"{a.spec!r} ({len(a.values)} points, {a.values[0]:g}..{a.values[-1]:g})"


def point_key(values: dict, swept: Sequence[str]) -> str:
    """``k1=5;k3=0.1``: the swept coordinates of a point (``fixed`` when none is swept)."""
    return ";".join(f"{n}={values[n]!r}" for n in swept) or "fixed"


def _plain(d: dict) -> dict:
    """JSON-stable copy of an options dict (numbers, strings, bools, lists)."""
    out = {}
    for k, v in sorted(d.items()):
        if isinstance(v, (bool, int, float, str)) or v is None:
            out[str(k)] = v
        elif isinstance(v, dict):
            out[str(k)] = _plain(v)
        elif isinstance(v, (list, tuple)):
            out[str(k)] = [x for x in v]
        else:
            raise BadInputError(f"option {k!r} must be a number, string or list, got {v!r}")
    return out


# ----------------------------------------------------------------------------- grid files
#: Keys a grid file may hold besides the quantities.
GRID_FILE_KEYS = ("method", "methods", "require", "options")


def toml_key_line(text: str, key: str, start: int = 1) -> int | None:
    """1-based line of the first ``key = ...`` at or after line ``start`` in TOML ``text``."""
    pat = re.compile(rf'^\s*(?:"{re.escape(key)}"|{re.escape(key)})\s*=')
    for i, line in enumerate(text.splitlines()[start - 1:], start=start):
        if pat.match(line):
            return i
    return None


def read_toml(path: Path, what: str = "") -> tuple[dict, str]:
    """Parse a TOML file; one-line BadInputError naming the file (and line) on failure.

    Returns ``(data, text)`` so callers can name lines of fields later.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInputError(f"cannot read {what + ' ' if what else ''}{path}: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise BadInputError(f"{path}: {toml_error_line(exc, text)}") from None


def toml_error_line(exc: tomllib.TOMLDecodeError, text: str | None = None) -> str:
    """``line N, column M: message`` from a TOMLDecodeError.

    tomllib puts ``(at line N, column M)`` or ``(at end of document)`` in its
    message; for the latter the last line of ``text`` is named.
    """
    msg = str(exc)
    m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
    if m:
        base = msg[: m.start()].strip()
        return f"line {m.group(1)}, column {m.group(2)}: {base}"
    m = re.search(r"\(at end of document\)", msg)
    if m:
        last = len(text.splitlines()) if text is not None else None
        return (f"line {last} (end of file): " if last else "end of file: ") + msg[: m.start()].strip()
    return msg


def load_grid_file(path: Path) -> dict:
    """Read a grid TOML file into ``{"ranges": {...}, "methods": ..., "require": ..., "options": ...}``.

    The file holds top-level keys ``k1 .. k4``, ``L``, ``L_dot`` (a number,
    ``"a:b:n"``, ``"a:b:logn"`` or an array), and optionally ``methods``
    (string or array), ``require`` and an ``[options]`` table.

    Raises
    ------
    BadInputError
        Unreadable file, TOML syntax error (line named), unknown key (name and
        line), or a malformed range (name and line).
    """
    path = Path(path)
    data, text = read_toml(path, "grid file")
    ranges, out = {}, {}
    for key, value in data.items():
        line = toml_key_line(text, key)
        where = f"{path}" + (f" line {line}" if line else "")
        if key in DIMENSIONS:
            try:
                parse_axis(key, value)
            except BadInputError as exc:
                raise BadInputError(f"{where}: {exc}") from None
            ranges[key] = value
        elif key in ("method", "methods"):
            if isinstance(value, str):
                value = [value]
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise BadInputError(f"{where}: {key} must be a string or an array of strings")
            out["methods"] = value
        elif key == "require":
            if not isinstance(value, str):
                raise BadInputError(f"{where}: require must be a string")
            out["require"] = value
        elif key == "options":
            if not isinstance(value, dict):
                raise BadInputError(f"{where}: options must be a table")
            out["options"] = value
        else:
            known = ", ".join(DIMENSIONS + GRID_FILE_KEYS)
            kind = "gain name" if re.fullmatch(r"k\d+", key) else "key"
            raise BadInputError(f"{where}: unknown {kind} {key!r}; expected one of {known}")
    out["ranges"] = ranges
    return out


# ----------------------------------------------------------------------------- records
def _scalar(v: Any) -> Any:
    """JSON scalar for ``v`` or a sentinel ``_SKIP`` (arrays, dicts, long strings)."""
    try:
        import numpy as np
        if isinstance(v, np.generic):
            v = v.item()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, str):
        return v if len(v) <= _MAX_STR else _SKIP
    return _SKIP


_SKIP = object()


def key_numbers(evidence: dict) -> dict:
    """The key numbers of a method's evidence, generically.

    Top-level scalars are kept; the scalar entries of ``bounds`` and
    ``verification`` are flattened in (``S_norm``, ``Z_norm``,
    ``S_bound_kind``, ``float_margin``, ``exact``, ...); matrices, long
    strings and other nested structures are dropped (they belong in a
    certificate, not a sweep table).
    """
    out: dict = {}
    for k, v in evidence.items():
        if k in _FLATTEN and isinstance(v, dict):
            for kk, vv in v.items():
                s = _scalar(vv)
                if s is not _SKIP:
                    out.setdefault(kk, s)
            continue
        s = _scalar(v)
        if s is not _SKIP:
            out[k] = s
    return out


_CERTIFY_LOCK = threading.Lock()


def run_chunk(points: list[tuple[int, str, dict]], methods: Sequence[str], require: str,
              options: dict, families: dict | None = None, fingerprint: str = "") -> list[dict]:
    """Certify a chunk of points in this (worker) process; returns one record per point.

    Runs each method separately through :func:`gainsynth.pipeline.run_methods` so
    that its time is measured.  A method raising an error does not lose the
    point: its verdict is recorded as ``error`` with the message.  Calls are
    serialised by a process-wide lock, so thread-based executors (a dask
    cluster with ``processes=False``) cannot race on the families' cached
    problems.

    Parameters
    ----------
    points : list of (index, key, values)
    methods, require, options
        As in :func:`gainsynth.pipeline.run_methods`.
    families : dict, optional
        The parent's :data:`gainsynth.pipeline.FAMILIES` registry, merged into
        the worker's so plug-in families registered in the parent are found.
    fingerprint : str
        Grid fingerprint stamped on every record.
    """
    from gainsynth import pipeline as cert_mod
    from gainsynth.gains import Disturbance, Gains

    if families:
        for name, target in families.items():
            cert_mod.FAMILIES.setdefault(name, target)
    records = []
    for index, key, values in points:
        t_point = time.perf_counter()
        gains = Gains(*(values[n] for n in GAIN_NAMES))
        dist = Disturbance(L=values["L"], L_dot=values["L_dot"])
        per_method: dict = {}
        for m in methods:
            t0 = time.perf_counter()
            try:
                with _CERTIFY_LOCK, warnings.catch_warnings():
                    # solver chatter ("Solution may be inaccurate") is already a verdict: unknown
                    warnings.simplefilter("ignore", UserWarning)
                    rep = cert_mod.run_methods(gains, dist, methods=(m,), require=m,
                                               options=cert_mod.flat_options(options, (m,), strict=False))
                res = rep.results[m]
                entry = {"verdict": res.verdict.value, **key_numbers(res.evidence),
                         "reason": res.reason[:_MAX_STR * 2]}
            except Exception as exc:  # noqa: BLE001 - recorded, never lost
                entry = {"verdict": "error", "reason": f"{type(exc).__name__}: {exc}"[:_MAX_STR * 2]}
            entry["seconds"] = round(time.perf_counter() - t0, 6)
            per_method[cert_mod.json_key(m)] = entry
        req = per_method[cert_mod.json_key(require)]
        records.append({
            "index": index, "key": key, "grid": fingerprint[:16],
            "gains": {n: values[n] for n in GAIN_NAMES},
            "disturbance": {"L": values["L"], "L_dot": values["L_dot"]},
            "methods": per_method, "passed": req["verdict"] == "certified",
            "seconds": round(time.perf_counter() - t_point, 6), "pid": os.getpid(),
        })
    return records


# ----------------------------------------------------------------------------- results file
@dataclass
class LoadedResults:
    """Records read from ``results.jsonl``.

    Attributes
    ----------
    records : dict
        index -> record (the first occurrence of each index).
    torn_offset : int or None
        Byte offset where a torn last line starts (None when the file ends
        with a complete line).
    duplicates : int
        Lines repeating an index already seen (ignored).
    """

    records: dict[int, dict]
    torn_offset: int | None = None
    duplicates: int = 0


def load_results(path: Path, spec: GridSpec | None = None) -> LoadedResults:
    """Read ``results.jsonl``, detecting a torn last line.

    Parameters
    ----------
    path : Path
        The results file (missing file -> no records).
    spec : GridSpec, optional
        When given, every record must belong to it (index in range, key and
        grid fingerprint matching); otherwise :class:`BadInputError`.

    Raises
    ------
    BadInputError
        A corrupt line that is not the last one (not a crash of this tool),
        or a record from another grid.
    """
    path = Path(path)
    if not path.exists():
        return LoadedResults({})
    data = path.read_bytes()
    out = LoadedResults({})
    pos, lineno = 0, 0
    fp = spec.fingerprint[:16] if spec is not None else None
    while pos < len(data):
        nl = data.find(b"\n", pos)
        lineno += 1
        if nl < 0:                     # no newline: a torn last line
            out.torn_offset = pos
            break
        raw = data[pos:nl]
        try:
            rec = json.loads(raw)
            if not isinstance(rec, dict) or not isinstance(rec.get("index"), int):
                raise ValueError("not a sweep record")
        except (ValueError, UnicodeDecodeError):
            if nl == len(data) - 1:   # the last line, newline written but content torn
                out.torn_offset = pos
                break
            raise BadInputError(f"{path} line {lineno} is corrupt (not a torn last line from a crash); "
                                "move the file away or repair that line") from None
        if spec is not None:
            idx = rec["index"]
            if rec.get("grid") != fp or not 0 <= idx < spec.n_points or rec.get("key") != spec.point(idx).key:
                raise BadInputError(f"{path} line {lineno} (point {rec.get('key')!r}) is from a different "
                                    "grid than sweep.json; refusing to mix results")
        if rec["index"] in out.records:
            out.duplicates += 1
        else:
            out.records[rec["index"]] = rec
        pos = nl + 1
    return out


class ResultsWriter:
    """Append complete JSON lines durably: one ``write()`` per batch, then ``fsync``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def write(self, records: Iterable[dict]) -> None:
        data = b"".join(json.dumps(r, allow_nan=False, separators=(",", ":")).encode() + b"\n"
                        for r in records)
        if not data:
            return
        view = memoryview(data)
        while view:                          # one write() normally; loop only on a short write
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> "ResultsWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _truncate(path: Path, offset: int) -> None:
    with open(path, "r+b") as fh:
        fh.truncate(offset)
        fh.flush()
        os.fsync(fh.fileno())


def _write_json_atomic(path: Path, obj: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, allow_nan=False)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _stored_fingerprint(spec_path: Path) -> str | None:
    try:
        return json.loads(spec_path.read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, ValueError, AttributeError):
        return None


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Exclusive lock on OUT so two sweeps never append to the same file."""
    import fcntl
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BadInputError(f"{out} is in use by another running sweep") from None
        yield
    finally:
        os.close(fd)


def prepare_out(out: Path) -> Path:
    """Create OUT (and parents) and check it is writable; BadInputError otherwise."""
    out = Path(out).expanduser()
    if out.exists() and not out.is_dir():
        raise BadInputError(f"cannot use {out} as output directory: it is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise BadInputError(f"cannot write to output directory {out}: {exc.strerror or exc}") from None
    return out


# ----------------------------------------------------------------------------- progress
class Progress:
    """A one-line progress bar with rate and ETA on stderr (only when enabled)."""

    def __init__(self, total: int, done: int, enabled: bool, stream=None) -> None:
        self.total, self.done, self.enabled = total, done, enabled
        self.stream = stream or sys.stderr
        self.start_done = done
        self.t0 = time.perf_counter()
        self._last = 0.0

    @staticmethod
    def auto() -> bool:
        """On when stderr is a terminal and no ``CI`` environment variable is set."""
        ci = os.environ.get("CI", "")
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):
            tty = False
        return tty and ci.lower() in ("", "0", "false", "no")

    @property
    def rate(self) -> float:
        dt = time.perf_counter() - self.t0
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def update(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self._draw()

    def _draw(self) -> None:
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(width * frac) + "." * (width - int(width * frac))
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta_s = _fmt_seconds(eta) if math.isfinite(eta) else "--:--"
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {rate:6.1f} pts/s ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()


def _fmt_seconds(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m:02d}:{sec:02d}"


# ----------------------------------------------------------------------------- the sweep
@dataclass
class SweepSummary:
    """What a sweep run did."""

    out: Path
    n_points: int
    already_done: int
    computed: int
    seconds: float
    executor: str
    torn_line_dropped: bool = False
    interrupted: bool = False

    @property
    def complete(self) -> bool:
        return self.already_done + self.computed >= self.n_points

    @property
    def rate(self) -> float:
        return self.computed / self.seconds if self.seconds > 0 else 0.0


def auto_chunk_size(n_todo: int, workers: int) -> int:
    """Points per task: about 4 tasks per worker, between 1 and 32 points each."""
    return max(1, min(32, math.ceil(n_todo / max(1, 4 * workers))))


def run_sweep(spec: GridSpec, out: Path, *, resume: bool = False, executor: str | Executor = "process",
              workers: int | None = None, scheduler: str | None = None, chunk_size: int | None = None,
              progress: bool | None = None, on_records: Callable[[list[dict]], None] | None = None
              ) -> SweepSummary:
    """Run (or resume) a sweep into directory ``out``.

    Parameters
    ----------
    spec : GridSpec
    out : Path
        Output directory (created).  Holds ``sweep.json`` and ``results.jsonl``.
    resume : bool
        Continue a sweep in ``out``: points already in ``results.jsonl`` are
        skipped, a torn last line is dropped; refused if ``sweep.json``
        describes a different grid.  Without it, an ``out`` that already
        holds results is refused.
    executor : {"process", "dask", "inline"} or Executor
        Back-end (see :mod:`gainsynth.executors`), or an open executor.
    workers, scheduler
        Passed to :func:`gainsynth.executors.open_executor`.
    chunk_size : int, optional
        Points per task (default :func:`auto_chunk_size`).
    progress : bool, optional
        Progress bar on stderr (default :meth:`Progress.auto`).
    on_records : callable, optional
        Called with each batch of records after it is durably written.

    Returns
    -------
    SweepSummary
        ``interrupted`` is set when a KeyboardInterrupt stopped the run
        (everything written so far is durable; ``--resume`` continues).

    Raises
    ------
    BadInputError
        Unwritable ``out``, existing results without ``resume``, a different
        grid on resume, a corrupt results file.
    """
    from gainsynth import pipeline as cert_mod
    from gainsynth.executors import check_executor_args, default_workers, open_executor

    if not isinstance(executor, Executor):
        check_executor_args(executor, workers, scheduler)      # before anything is written
    if chunk_size is not None and chunk_size < 1:
        raise BadInputError(f"--chunk-size must be >= 1, got {chunk_size}")
    out = prepare_out(out)
    spec_path, results_path = out / SPEC_FILE, out / RESULTS_FILE
    with _locked(out):
        torn = False
        nothing_recorded = not results_path.exists() or results_path.stat().st_size == 0
        if spec_path.exists() and nothing_recorded and _stored_fingerprint(spec_path) == spec.fingerprint:
            resume = True          # same grid, nothing computed yet (e.g. the executor failed to start)
        if spec_path.exists() or results_path.exists():
            if not resume:
                raise BadInputError(f"{out} already holds a sweep ({SPEC_FILE}/{RESULTS_FILE}); "
                                    "pass --resume to continue it or choose another --out")
            if not spec_path.exists():
                raise BadInputError(f"cannot resume: {results_path} exists but {spec_path} is missing, "
                                    "so its grid is unknown")
            try:
                stored_json = json.loads(spec_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise BadInputError(f"cannot resume: {spec_path} is unreadable ({exc})") from None
            if stored_json.get("format") != SPEC_FORMAT:
                raise BadInputError(f"cannot resume: {spec_path} is not a {SPEC_FORMAT} file")
            stored = GridSpec.from_json(stored_json)
            if stored.fingerprint != spec.fingerprint or stored_json.get("fingerprint") != spec.fingerprint:
                diffs = stored.differences(spec) or ["its fingerprint differs"]
                raise BadInputError(f"cannot resume {out}: it holds a different grid: " + "; ".join(diffs))
            loaded = load_results(results_path, spec)
            if loaded.torn_offset is not None:
                _truncate(results_path, loaded.torn_offset)
                torn = True
        else:
            loaded = LoadedResults({})
            _write_json_atomic(spec_path, {
                "format": SPEC_FORMAT, "fingerprint": spec.fingerprint, "n_points": spec.n_points,
                **spec.to_json(), "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                "tool": {"name": "gainsynth", "version": __version__}})

        done = set(loaded.records)
        todo = [p for p in spec.points() if p.index not in done]
        bar = Progress(spec.n_points, len(done), Progress.auto() if progress is None else progress)
        t0 = time.perf_counter()
        computed, interrupted, desc = 0, False, "none (nothing to do)"
        families = dict(cert_mod.FAMILIES)

        def payload(chunk):
            return ([(p.index, p.key, p.values) for p in chunk], list(spec.methods), spec.require,
                    spec.options, families, spec.fingerprint)

        if isinstance(executor, Executor):
            ctx = contextlib.nullcontext(
                (executor, type(executor).__name__, default_workers() if workers is None else workers))
        elif todo:
            ctx = open_executor(executor, workers, scheduler)
        else:
            ctx = contextlib.nullcontext((None, desc, 1))
        with ResultsWriter(results_path) as writer:
            try:
                with ctx as (ex, desc, slots):
                    size = chunk_size or auto_chunk_size(len(todo), slots)
                    chunks = (todo[i:i + size] for i in range(0, len(todo), size))
                    pending: set[Future] = set()
                    # Keep a bounded queue (2 tasks per worker slot in flight) so Ctrl-C
                    # stops quickly and memory stays flat for huge grids.
                    for chunk in itertools.islice(chunks, max(2, 2 * slots)):
                        pending.add(ex.submit(run_chunk, *payload(chunk)))
                    while pending:
                        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in finished:
                            records = fut.result()
                            writer.write(records)
                            computed += len(records)
                            bar.update(len(records))
                            if on_records is not None:
                                on_records(records)
                        for chunk in itertools.islice(chunks, len(finished)):
                            pending.add(ex.submit(run_chunk, *payload(chunk)))
            except KeyboardInterrupt:
                interrupted = True
            finally:
                bar.close()
        return SweepSummary(out, spec.n_points, len(done), computed, time.perf_counter() - t0,
                            desc, torn, interrupted)
