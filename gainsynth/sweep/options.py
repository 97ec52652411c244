"""Method options of a sweep, normalised so that equal computations have equal fingerprints."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gainsynth.errors import BadInputError

__all__ = ["normalise_options"]


def _option_default(key: str, methods: Sequence[str]) -> Any:
    """Default of option ``key`` in the ``Options`` of ``methods`` (``_NO_DEFAULT`` if none, or if they differ)."""
    from gainsynth.pipeline import family

    defaults = []
    for m in methods:
        try:
            opts = family(m).Options()
        except Exception:  # noqa: BLE001 - an unknown or broken family has no defaults to drop
            return _NO_DEFAULT
        defaults.append(getattr(opts, key, _NO_DEFAULT))
    return defaults[0] if defaults and all(d == defaults[0] for d in defaults) else _NO_DEFAULT


_NO_DEFAULT = object()


def _plain_value(k: str, v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return list(v)
    if isinstance(v, (bool, int, float, str)) or v is None:
        return v
    raise BadInputError(f"option {k!r} must be a number, string, list or table, got {v!r}")


def normalise_options(options: dict) -> dict:
    """JSON-stable, canonical copy of a grid's method options.

    Two option sets that make the methods compute the same thing normalise to
    the same dict: an option equal to its method's default (the family's
    ``Options`` dataclass, e.g. prop1's ``gamma = 1.0``) is dropped, a number
    whose default is a float becomes a float (``gamma = 1`` is ``gamma = 1.0``),
    and per-method tables (``{"prop1": {"gamma": 2.0}}``) are normalised the
    same way (an empty one is dropped).  The grid fingerprint is computed from
    the normalised options, so ``--resume --gamma 1`` matches a run made with
    the default.

    Parameters
    ----------
    options : dict
        Flat option names (routed by :func:`gainsynth.pipeline.flat_options`)
        and/or tables keyed by method name.

    Returns
    -------
    dict
        Sorted by key.

    Raises
    ------
    BadInputError
        A value that is not a number, string, bool, list or table.
    """
    from gainsynth.pipeline import FAMILIES, FLAT_OPTIONS

    def one(key: str, value: Any, owners: Sequence[str]) -> Any:
        v = _plain_value(key, value)
        default = _option_default(key, owners) if owners else _NO_DEFAULT
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if isinstance(default, tuple):
            default = list(default)
        return _NO_DEFAULT if default is not _NO_DEFAULT and v == default else v

    out: dict[str, Any] = {}
    for k, v in sorted(options.items()):
        key = str(k)
        method = key.strip().lower().replace("_", "-")
        if isinstance(v, dict):
            owners = (method,) if method in FAMILIES else ()
            table = {str(kk): one(str(kk), vv, owners) for kk, vv in sorted(v.items())}
            table = {kk: vv for kk, vv in table.items() if vv is not _NO_DEFAULT}
            if table:
                out[key] = table
            continue
        value = one(key, v, FLAT_OPTIONS.get(key, ()))
        if value is not _NO_DEFAULT:
            out[key] = value
    return out
