"""One atomic-write helper: a file is either its old content or its complete new content.

Every writer of results (certificate files, sweep specs and summaries, caches) goes
through :func:`atomic_write`: the content goes to a uniquely named temporary file in
the target's own directory, is flushed and fsynced, then renamed over the target.  On
any failure the temporary file is removed, so nothing like ``cert.json.tmp`` is left.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from gainsynth.errors import BadInputError

__all__ = ["atomic_write", "check_writable"]


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early (BadInputError) when ``path`` cannot be written as a file.

    Called before expensive work so that a bad ``--save``/``--out`` target never
    costs a computed result.
    """
    p = Path(path).expanduser()
    if p.is_dir():
        raise BadInputError(f"cannot write {path}: it is a directory (give a file name)")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise BadInputError(f"cannot write {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise BadInputError(f"cannot write {path}: directory {parent} is not writable")
    return p


def _read_umask() -> int:
    mask = os.umask(0)      # the only portable way to read it; done once, at import
    os.umask(mask)
    return mask


#: The process umask, read once at import (reading it later would race with other threads).
_UMASK = _read_umask()


def atomic_write(path: str | os.PathLike, data: str | bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically and return the path.

    Raises
    ------
    BadInputError
        When ``path`` is a directory or its directory does not exist (nothing written).
    OSError
        Other I/O failures (the temporary file is removed first).
    """
    p = check_writable(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.resolve().parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)      # mkstemp makes 0600; a normal file gets 0666 & ~umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p
