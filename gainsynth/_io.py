"""Where results may be written, and one atomic-write helper for every writer.

Every writer of results (certificate files, ``check --junit``, sweep specs and summaries,
reports, circuit outputs, caches) goes through :func:`atomic_write`: the content goes to a
uniquely named temporary file in the target's own directory, is flushed and fsynced, then
renamed over the target.  On any failure the temporary file is removed, so nothing like
``cert.json.tmp`` is left.

What may be a target (:func:`check_writable`, also called by the CLI before any work):

* an absent path whose directory exists and is writable, or an existing regular file;
* a symbolic link is written *through*: the rules apply to the path it resolves to, and the
  rename happens there, so the link survives and points at the new content (a dangling link
  is fine when its target's directory exists);
* refused with :class:`~gainsynth.errors.BadInputError` (exit 2): a directory, a character
  or block device, a FIFO, a socket, a symlink loop, and any path that resolves under
  ``/proc`` or ``/sys``.  Nothing is opened or written when a target is refused.
"""
from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from gainsynth.errors import BadInputError

__all__ = ["FORBIDDEN_ROOTS", "atomic_write", "check_output_dir", "check_writable"]

#: Pseudo-filesystems no result is ever written under (checked on the resolved path).
FORBIDDEN_ROOTS: tuple[Path, ...] = (Path("/proc"), Path("/sys"))

_SPECIAL_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                  (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def _resolve(path: str | os.PathLike) -> tuple[Path, Path]:
    """``(given path with ~ expanded, the path every symlink of it resolves to)``."""
    given = Path(path).expanduser()
    try:
        return given, Path(os.path.realpath(given, strict=False))
    except (OSError, RuntimeError, ValueError) as exc:
        raise BadInputError(f"cannot write {path}: {exc}") from None


def _refuse_forbidden_root(path: str | os.PathLike, candidates: Iterable[Path],
                           forbidden_roots: Sequence[str | os.PathLike]) -> None:
    for root in forbidden_roots:
        root_paths = {Path(root), Path(os.path.realpath(root))}
        for c in candidates:
            if any(c == r or r in c.parents for r in root_paths):
                raise BadInputError(f"cannot write {path}: it is under {root}, which is not a place for files")


def _kind_of(st: os.stat_result) -> str | None:
    """What a non-regular, non-directory file is (None for a regular file or a directory)."""
    return next((name for test, name in _SPECIAL_KINDS if test(st.st_mode)), None)


def check_writable(path: str | os.PathLike, *,
                   forbidden_roots: Sequence[str | os.PathLike] = FORBIDDEN_ROOTS) -> Path:
    """Check that ``path`` may be (re)placed by a regular file; return the path to replace.

    Called before expensive work so that a bad ``--save``/``--out`` target never costs a
    computed result, and again by :func:`atomic_write` just before it writes.  Nothing is
    opened or written here.

    Parameters
    ----------
    path : str or PathLike
        The output file as the user gave it (``~`` is expanded).
    forbidden_roots : sequence of path
        Directories nothing may be written under (default :data:`FORBIDDEN_ROOTS`,
        ``/proc`` and ``/sys``); compared with the path before and after resolving links.

    Returns
    -------
    Path
        The resolved target: ``path`` itself, or the file a symlink chain ends at.

    Raises
    ------
    BadInputError
        A directory, device, FIFO or socket (itself or behind a symlink), a symlink loop, a
        path under a forbidden root, a missing or unwritable directory.
    """
    given, target = _resolve(path)
    _refuse_forbidden_root(path, (Path(os.path.abspath(given)), target), forbidden_roots)
    via = f" (a symlink to {target})" if os.path.islink(given) else ""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise BadInputError(f"cannot write {path}{via}: {exc.strerror or exc}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise BadInputError(f"cannot write {path}{via}: it is a directory (give a file name)")
        kind = _kind_of(st)
        if kind is not None or not stat.S_ISREG(st.st_mode):
            raise BadInputError(f"cannot write {path}{via}: it is {kind or 'not a regular file'}; "
                                "outputs go to regular files only")
    parent = target.parent
    if not parent.is_dir():
        raise BadInputError(f"cannot write {path}{via}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise BadInputError(f"cannot write {path}{via}: directory {parent} is not writable")
    return target


def check_output_dir(directory: str | os.PathLike, names: Iterable[str] = (), *,
                     forbidden_roots: Sequence[str | os.PathLike] = FORBIDDEN_ROOTS) -> Path:
    """Check, before any work, that ``directory`` can hold the output files ``names``.

    ``directory`` may be absent (it will be created) or a directory (a symlink to one is
    followed); it must not resolve under a forbidden root.  Every ``names`` entry already
    present in it must pass :func:`check_writable` (a regular file, or a symlink to one).

    Parameters
    ----------
    directory : str or PathLike
        The output directory as the user gave it.
    names : iterable of str
        File names that will be written inside it.
    forbidden_roots : sequence of path
        As for :func:`check_writable`.

    Returns
    -------
    Path
        ``directory`` with ``~`` expanded.

    Raises
    ------
    BadInputError
        ``directory`` is something other than a directory, is under a forbidden root, or a
        named file in it may not be replaced.
    """
    given, target = _resolve(directory)
    _refuse_forbidden_root(directory, (Path(os.path.abspath(given)), target), forbidden_roots)
    try:
        st = os.stat(target)
    except (FileNotFoundError, NotADirectoryError):
        st = None           # to be created; the writer reports a parent that is not a directory
    except OSError as exc:
        raise BadInputError(f"cannot use {directory} as output directory: {exc.strerror or exc}") from None
    if st is not None and not stat.S_ISDIR(st.st_mode):
        kind = _kind_of(st) or ("a file, not a directory" if stat.S_ISREG(st.st_mode) else "not a directory")
        raise BadInputError(f"cannot use {directory} as output directory: it is {kind}")
    if st is not None:
        for name in names:
            check_writable(given / name, forbidden_roots=forbidden_roots)
    return given


def _read_umask() -> int:
    mask = os.umask(0)      # the only portable way to read it; done once, at import
    os.umask(mask)
    return mask


#: The process umask, read once at import (reading it later would race with other threads).
_UMASK = _read_umask()


def atomic_write(path: str | os.PathLike, data: str | bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically and return ``path`` (``~`` expanded).

    The target must pass :func:`check_writable`; a symlink is written through (its resolved
    target is replaced, the link itself is kept).

    Raises
    ------
    BadInputError
        ``path`` may not be replaced (a directory, device, FIFO, socket, under ``/proc`` or
        ``/sys``, or its directory is missing or unwritable): nothing is written.
    OSError
        Other I/O failures (the temporary file is removed first).
    """
    target = check_writable(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)      # mkstemp makes 0600; a normal file gets 0666 & ~umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return Path(path).expanduser()
