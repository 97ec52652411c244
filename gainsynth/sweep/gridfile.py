"""Grid files: a sweep's ranges, methods and options in TOML.

A grid file holds top-level keys ``k1 .. k4``, ``L``, ``L_dot`` (a number,
``"a:b:n"``, ``"a:b:logn"`` or an array), and optionally ``methods`` (a
string or an array), ``require`` and an ``[options]`` table.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from gainsynth._toml import read_toml, toml_key_line
from gainsynth.errors import BadInputError
from gainsynth.sweep.grid import DIMENSIONS, parse_axis

__all__ = ["GRID_FILE_KEYS", "load_grid_file"]

#: Keys a grid file may hold besides the quantities.
GRID_FILE_KEYS = ("method", "methods", "require", "options")


def load_grid_file(path: Path) -> dict:
    """Read a grid TOML file (see the module docstring for its keys).

    Parameters
    ----------
    path : Path
        The grid file.

    Returns
    -------
    dict
        ``{"ranges": {quantity: spec}, "methods": [...], "require": str,
        "options": {...}}`` (only the keys the file sets, besides ``ranges``).

    Raises
    ------
    BadInputError
        Unreadable file, TOML syntax error (line named), unknown key (name and
        line), or a malformed range (name and line).
    """
    path = Path(path)
    data, text = read_toml(path, "grid file")
    ranges: dict[str, Any] = {}
    out: dict[str, Any] = {}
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
            names = [value] if isinstance(value, str) else value
            if not isinstance(names, list) or not all(isinstance(v, str) for v in names):
                raise BadInputError(f"{where}: {key} must be a string or an array of strings")
            out["methods"] = names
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

