"""The one small interface every certificate family implements.

A family turns (gains, disturbance, options) into a :class:`MethodResult`:
build its LMIs, solve, re-check the answer independently of the solver, and
say ``certified``, ``infeasible`` or ``unknown`` with the reason and evidence.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

from gainsynth.gains import Disturbance, Gains


class Verdict(str, enum.Enum):
    CERTIFIED = "certified"
    INFEASIBLE = "infeasible"
    UNKNOWN = "unknown"

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.value


@dataclass
class MethodResult:
    """Outcome of one certificate family on one gain set.

    Attributes
    ----------
    method : str
        Family name (``prop1``, ``ellipsoid``, ``finite-time``).
    verdict : Verdict
    reason : str
        One or two sentences a control engineer can act on.
    evidence : dict
        JSON-ready numbers backing the verdict (witness, P, margins, ...).
    certificate : Any
        Family-specific object (e.g. an ellipsoid certificate) or None.
    """

    method: str
    verdict: Verdict
    reason: str
    evidence: dict = field(default_factory=dict)
    certificate: Any = None

    @property
    def certified(self) -> bool:
        return self.verdict is Verdict.CERTIFIED

    def to_json(self) -> dict:
        out = {"verdict": self.verdict.value, "reason": self.reason, "evidence": self.evidence}
        return out


@runtime_checkable
class CertificateFamily(Protocol):
    """What every family provides."""

    name: ClassVar[str]

    def certify(self, gains: Gains, disturbance: Disturbance, **options: Any) -> MethodResult:
        """Build, solve, verify; never report ``certified`` without the re-check."""

    def explain(self, gains: Gains, disturbance: Disturbance) -> str:
        """Human-readable derivation with the user's numbers substituted."""
