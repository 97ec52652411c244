"""A sweep directory on disk: the results file, the spec file, the lock.

Results stream to ``OUT/results.jsonl``, one JSON object per line, appended
by the parent process only, each batch of complete lines with a single
``write()`` on an ``O_APPEND`` descriptor followed by ``fsync``.  A crash can
therefore leave at most a *torn* last line (one without its trailing
newline), which :func:`load_results` detects and ``--resume`` truncates away
and recomputes.  A complete line that is not a sweep record is *corrupt*,
wherever it is: it was not written by a crash of this tool, so it is refused
rather than silently dropped.  So is a complete line repeating an index already
seen (this tool writes each point once), and, when the grid is known, a line
whose index, key or gains and disturbance are not exactly those of its grid
point (:func:`check_point`): a row's certificate is re-checked against the gains
the row names, so those must be the grid point's.

``OUT/sweep.json`` (the grid spec and its fingerprint) is written atomically
through :func:`gainsynth._io.atomic_write`.  While a sweep runs it holds an
exclusive ``flock`` on the directory itself, so nothing like a lock file is
left behind.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import stat
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from gainsynth._io import atomic_write, check_output_dir
from gainsynth._strict import load_json
from gainsynth.errors import BadInputError
from gainsynth.sweep.grid import GAIN_NAMES, SPEC_FILE, GridSpec

__all__ = ["LEGACY_LOCK_FILE", "RESULTS_FILE", "SPEC_FILE", "SPEC_FORMAT", "LoadedResults", "ResultsWriter",
           "check_point", "load_results", "locked", "prepare_out", "stored_fingerprint", "truncate", "write_json"]

RESULTS_FILE = "results.jsonl"
SPEC_FORMAT = "gainsynth-sweep/1"
#: Lock file of earlier versions (removed when found; the lock is now on the directory).
LEGACY_LOCK_FILE = ".sweep.lock"


@dataclass
class LoadedResults:
    """Records read from ``results.jsonl``.

    Attributes
    ----------
    records : dict
        index -> record (each index occurs once; a repeated one is refused).
    torn_offset : int or None
        Byte offset where a torn last line (no trailing newline) starts; None
        when the file ends with a complete line.
    """

    records: dict[int, dict]
    torn_offset: int | None = None


def _same(stored: object, expected: float | None) -> bool:
    """``stored`` (a JSON value) is exactly the grid's ``expected`` number (or both are None)."""
    if expected is None or stored is None:
        return stored is None and expected is None
    return isinstance(stored, (int, float)) and not isinstance(stored, bool) and float(stored) == expected


def check_point(rec: dict, spec: GridSpec, where: str, *, grid: str | None = None,
                method_keys: frozenset[str] | None = None) -> None:
    """Refuse a record that is not exactly the grid point its index names.

    Parameters
    ----------
    rec : dict
        A record with an integer ``index``.
    spec : GridSpec
        The sweep's grid.
    where : str
        ``"FILE line N"``, the start of every message.
    grid, method_keys : optional
        ``spec.fingerprint[:16]`` and the JSON keys of ``spec.methods``, when the caller
        checks many records (both are computed from ``spec`` otherwise).

    Raises
    ------
    BadInputError
        Another grid's fingerprint, an index outside the grid, a key other than the
        index's, malformed method entries (not one with a verdict per grid method), or
        gains / disturbance other than the grid point's (exactly, as floats).
    """
    from gainsynth.pipeline import json_key

    idx = rec["index"]
    if rec.get("grid") != (grid if grid is not None else spec.fingerprint[:16]):
        raise BadInputError(f"{where} (point {rec.get('key')!r}) is from a different grid than sweep.json; "
                            "refusing to mix results")
    if not 0 <= idx < spec.n_points:
        raise BadInputError(f"{where}: index {idx} is not a point of this grid (0 to {spec.n_points - 1})")
    point = spec.point(idx)
    if rec.get("key") != point.key:
        raise BadInputError(f"{where}: key {rec.get('key')!r} is not the key of index {idx} ({point.key!r})")
    methods = rec.get("methods")
    expected = method_keys if method_keys is not None else frozenset(json_key(m) for m in spec.methods)
    if not isinstance(methods, dict) or set(methods) != expected or not all(
            isinstance(e, dict) and isinstance(e.get("verdict"), str) for e in methods.values()):
        raise BadInputError(f"{where}: point {point.key!r} has malformed methods (expected an entry with a "
                            f"verdict for each of {', '.join(sorted(expected))})")
    for part, names in (("gains", GAIN_NAMES), ("disturbance", ("L", "L_dot"))):
        got = rec.get(part)
        if not isinstance(got, dict) or set(got) != set(names):
            raise BadInputError(f"{where}: point {point.key!r} has malformed {part} (expected {', '.join(names)})")
        for n in names:
            if not _same(got[n], point.values[n]):
                raise BadInputError(f"{where}: point {point.key!r} (index {idx}) carries {n} = {got[n]!r}, but "
                                    f"its grid point has {n} = {point.values[n]!r}; refusing a row that is not "
                                    "its grid point")


def load_results(path: Path, spec: GridSpec | None = None) -> LoadedResults:
    """Read ``results.jsonl``, detecting a torn last line.

    Parameters
    ----------
    path : Path
        The results file (a missing file holds no records).
    spec : GridSpec, optional
        When given, every record must be exactly its grid point (:func:`check_point`:
        grid fingerprint, index in range, key, gains and disturbance); otherwise
        :class:`BadInputError`.

    Returns
    -------
    LoadedResults

    Raises
    ------
    BadInputError
        A complete line that is not a sweep record (corrupt: not a torn write
        from a crash), a repeated index, or (with ``spec``) a record that is not
        its grid point; the message names the file and line.
    """
    path = Path(path)
    if not path.exists():
        return LoadedResults({})
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BadInputError(f"cannot read {path}: {exc.strerror or exc}") from None
    out = LoadedResults({})
    pos, lineno = 0, 0
    first_line: dict[int, int] = {}
    if spec is not None:
        from gainsynth.pipeline import json_key
        grid, keys = spec.fingerprint[:16], frozenset(json_key(m) for m in spec.methods)
    while pos < len(data):
        nl = data.find(b"\n", pos)
        lineno += 1
        if nl < 0:                     # no trailing newline: the torn last line of a crash
            out.torn_offset = pos
            break
        raw = data[pos:nl]
        try:
            rec = load_json(raw, source="line")
            if not isinstance(rec, dict) or not isinstance(rec.get("index"), int) or isinstance(rec["index"], bool):
                raise ValueError("not a sweep record")
        except ValueError as exc:
            last = " (the last line, complete with its newline)" if nl == len(data) - 1 else ""
            why = f" ({str(exc).removeprefix('line: ')})" if isinstance(exc, BadInputError) else ""
            raise BadInputError(f"{path} line {lineno}{last} is corrupt: it is not a sweep record{why}, and a crash "
                                "of gainsynth can only leave a last line without its newline; move the file "
                                "away or repair that line") from None
        where = f"{path} line {lineno}"
        if rec["index"] in first_line:
            raise BadInputError(f"{where}: index {rec['index']} appears again (first at line "
                                f"{first_line[rec['index']]}); each grid point is written once, so the file "
                                "is corrupt: move it away or remove the repeated line")
        if spec is not None:
            check_point(rec, spec, where, grid=grid, method_keys=keys)
        first_line[rec["index"]] = lineno
        out.records[rec["index"]] = rec
        pos = nl + 1
    return out


class ResultsWriter:
    """Append complete JSON lines durably: one ``write()`` per batch, then ``fsync``.

    Parameters
    ----------
    path : Path
        The results file (created when missing, never truncated).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        # O_NONBLOCK: a FIFO put in its place fails to open (ENXIO) instead of blocking forever
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK, 0o644)
        except OSError as exc:
            if exc.errno != errno.ENXIO:         # ENXIO: a FIFO (no reader), a device without driver
                raise
            raise BadInputError(f"cannot append to {self.path}: it is not a regular file") from None
        if not stat.S_ISREG(os.fstat(self._fd).st_mode):
            os.close(self._fd)
            self._fd = -1
            raise BadInputError(f"cannot append to {self.path}: it is not a regular file")

    def write(self, records: Iterable[dict]) -> None:
        """Append ``records`` (one line each) and fsync; nothing is written for an empty batch."""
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
        """Close the file (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def truncate(path: Path, offset: int) -> None:
    """Cut ``path`` at byte ``offset`` (dropping a torn last line) and fsync."""
    with open(path, "r+b") as fh:
        fh.truncate(offset)
        fh.flush()
        os.fsync(fh.fileno())


def write_json(path: Path, obj: dict) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (:func:`gainsynth._io.atomic_write`)."""
    atomic_write(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def stored_fingerprint(spec_path: Path) -> str | None:
    """The fingerprint recorded in a ``sweep.json`` (None when unreadable)."""
    try:
        value = load_json(spec_path.read_bytes(), source=SPEC_FILE).get("fingerprint")
    except (OSError, ValueError, AttributeError):
        return None
    return value if isinstance(value, str) else None


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Exclusive lock on directory ``out`` so two sweeps never append to the same file.

    The ``flock`` is taken on the directory itself and released when the
    descriptor is closed (also by the kernel when the process dies), so no
    lock file is created or left behind.

    Raises
    ------
    BadInputError
        Another sweep holds the lock.
    """
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BadInputError(f"{out} is in use by another running sweep") from None
        with contextlib.suppress(FileNotFoundError):
            (out / LEGACY_LOCK_FILE).unlink()
        yield
    finally:
        os.close(fd)


def prepare_out(out: Path) -> Path:
    """Create directory ``out`` (and parents) and check it is writable.

    Returns
    -------
    Path
        ``out`` with ``~`` expanded.

    Raises
    ------
    BadInputError
        ``out`` is a file, under ``/proc`` or ``/sys``, cannot be created or written, or
        its ``sweep.json`` / ``results.jsonl`` is not a regular file
        (:func:`gainsynth._io.check_output_dir`).
    """
    out = check_output_dir(out, (SPEC_FILE, RESULTS_FILE))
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
