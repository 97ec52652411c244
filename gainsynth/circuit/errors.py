"""Errors raised by the aerobatic circuit package."""
from __future__ import annotations

__all__ = ["CircuitError"]


class CircuitError(ValueError):
    """A circuit description or a run option is malformed.

    The message is a single line that names the source, the segment and the
    field at fault, e.g.
    ``circuit.toml: segment 3 ('looping'): missing field 'mu'``.
    """
