"""Errors raised by the aerobatic circuit package (light: imports no numpy, no numba).

Both sit in gainsynth's hierarchy (:mod:`gainsynth.errors`), so the CLI maps them
like every other gainsynth error:

* :class:`CircuitError` is bad input (a circuit file, a run option, a command-line
  value): a :class:`~gainsynth.errors.BadInputError`, CLI exit code 2.
* :class:`CircuitDivergedError` is a negative result: the input was well formed, but
  the simulated closed loop blew up (typically a step ``dt`` far too large for the
  gains).  It is a :class:`~gainsynth.errors.GainsynthError` but not bad input,
  CLI exit code 1.
"""
from __future__ import annotations

from typing import Any

from gainsynth.errors import BadInputError, GainsynthError

__all__ = ["CircuitError", "CircuitDivergedError"]


class CircuitError(BadInputError):
    """A circuit description or a run option is malformed.

    The message is a single line that names the source (the file, the Python
    argument or the command-line option), the segment and the field at fault, e.g.
    ``circuit.toml: segment 3 ('looping'): missing field 'mu'`` or
    ``--gains: k1 must be > 0, got 0.0``.
    """


class CircuitDivergedError(GainsynthError):
    """The simulated closed loop diverged (a state became non-finite or absurdly large).

    Attributes
    ----------
    time : float
        First sample time (s) at which the state was out of bounds.
    segment : int
        0-based index of the segment active at that time.
    result : object
        The :class:`~gainsynth.circuit.CircuitResult` of the run (histories up to the
        end, non-finite after the divergence), for inspection; never written to disk
        by the CLI.
    """

    def __init__(self, message: str, *, time: float, segment: int, result: Any = None) -> None:
        super().__init__(message)
        self.time = time
        self.segment = segment
        self.result = result
