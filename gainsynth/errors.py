"""Typed errors.  Every user-facing failure is one of these, with a one-line message.

The CLI maps them to exit codes: :class:`BadInputError` -> 2 (the user can fix the input),
:class:`CrossCheckViolation` -> 1 (a negative result), anything else -> 3 (an internal error,
never confused with a negative verdict).
"""

__all__ = ["GainsynthError", "BadInputError", "CrossCheckViolation"]


class GainsynthError(Exception):
    """Base class of all gainsynth errors."""


class BadInputError(GainsynthError, ValueError):
    """Input that no method can work with (bad gains, bounds, options, files)."""


class CrossCheckViolation(GainsynthError):
    """A simulation exceeded a certified bound: a bug or an unsound certificate."""
