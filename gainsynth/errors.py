"""Typed errors.  Every user-facing failure is one of these, with a one-line message."""


class GainsynthError(Exception):
    """Base class of all gainsynth errors."""


class BadInputError(GainsynthError, ValueError):
    """Input that no method can work with (bad gains, bounds, options, files)."""


class SolverError(GainsynthError):
    """The numerical solver failed in a way that yields no verdict."""


class VerificationError(GainsynthError):
    """A certificate failed its independent re-check."""


class CrossCheckViolation(GainsynthError):
    """A simulation exceeded a certified bound: a bug or an unsound certificate."""
