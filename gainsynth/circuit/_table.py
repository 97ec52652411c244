"""Typed access to one TOML table of a circuit file, with errors that name the place."""
from __future__ import annotations

import math
from collections.abc import Mapping

from gainsynth.circuit.errors import CircuitError

__all__ = ["Table"]


class Table:
    """Typed access to one TOML table with error messages that name the place."""

    def __init__(self, data, where, allowed):
        if not isinstance(data, Mapping):
            raise CircuitError(f"{where}: expected a table, got {type(data).__name__}")
        self.data, self.where = data, where
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise CircuitError(f"{where}: unknown field {unknown[0]!r} "
                               f"(allowed: {', '.join(sorted(allowed))})")

    def has(self, key):
        return key in self.data

    def _get(self, key, default, required):
        if key not in self.data:
            if required:
                raise CircuitError(f"{self.where}: missing field {key!r}")
            return default, False
        return self.data[key], True

    def number(self, key, default=None, *, required=True, check=None, what=""):
        value, present = self._get(key, default, required)
        if not present:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise CircuitError(f"{self.where}: field {key!r} must be a finite number, got {value!r}")
        value = float(value)
        if check is not None and not check(value):
            raise CircuitError(f"{self.where}: field {key!r} must be {what}, got {value!r}")
        return value

    def vector(self, key, default=None, *, required=True, length=3, scalar_ok=False,
               check=None, what=""):
        value, present = self._get(key, default, required)
        if not present:
            return value
        if scalar_ok and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * length
        if (not isinstance(value, list) or len(value) != length
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                       for v in value)):
            shape = f"a list of {length} finite numbers" + (" or a number" if scalar_ok else "")
            raise CircuitError(f"{self.where}: field {key!r} must be {shape}, got {value!r}")
        out = tuple(float(v) for v in value)
        if check is not None and not all(check(v) for v in out):
            raise CircuitError(f"{self.where}: field {key!r} must have entries {what}, got {value!r}")
        return out

    def choice(self, key, choices, default=None, *, required=False):
        value, present = self._get(key, default, required)
        if not present:
            return value
        if not isinstance(value, str) or value not in choices:
            raise CircuitError(f"{self.where}: field {key!r} must be one of "
                               f"{', '.join(repr(c) for c in choices)}, got {value!r}")
        return value

    def string(self, key, default="", *, required=False):
        value, present = self._get(key, default, required)
        if present and not isinstance(value, str):
            raise CircuitError(f"{self.where}: field {key!r} must be a string, got {value!r}")
        return value
