"""Optional family hooks: what the pipeline and the text output ask a family about its result.

:class:`gainsynth.families.base.CertificateFamily` is what every family must provide.  The
hooks below are optional: a family without one simply gets nothing from it (no floors, no
cross-check, no key numbers on its verdict line), so a plug-in family keeps working.  The
pipeline (:mod:`gainsynth.pipeline`) and ``cli/render.py`` only ever call these through
:func:`hook`; neither names a family.

=====================  ============================================================
hook                   meaning
=====================  ============================================================
``floors``             ``(result, gains, disturbance) -> dict | None``: entries added to
                       ``result.evidence["bounds"]`` (proven floors, certified/floor ratios).
``cross_check``        ``(result, gains, disturbance, options) -> CrossCheckResult | None``:
                       the family's certified claim attacked by adversarial simulation
                       (quick mode); None when nothing is claimed.
``summary``            ``(result) -> str | None``: the key numbers on the verdict line of
                       ``gainsynth certify``; None lets the caller say something generic.
``details``            ``(result) -> list[str]``: extra indented lines under the verdict.
``cross_check_text``   ``(cc_json) -> str``: what the cross-check line says was attacked.
=====================  ============================================================
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from gainsynth.families.base import MethodResult
from gainsynth.gains import DisturbanceBound, Gains

__all__ = ["FamilyHooks", "HOOKS", "hook"]

HOOKS = ("floors", "cross_check", "summary", "details", "cross_check_text")


class FamilyHooks(Protocol):
    """The optional hooks, all of them (a family implements any subset)."""

    def floors(self, result: MethodResult, gains: Gains, disturbance: DisturbanceBound) -> dict | None:
        """Entries to add to ``result.evidence["bounds"]``, or None."""

    def cross_check(self, result: MethodResult, gains: Gains, disturbance: DisturbanceBound,
                    options: Any) -> Any:
        """The adversarial simulation of this result's certified claim, or None."""

    def summary(self, result: MethodResult) -> str | None:
        """The key numbers of ``result`` in one line, or None."""

    def details(self, result: MethodResult) -> list[str]:
        """Extra lines (already indented) under the verdict."""

    def cross_check_text(self, cc: dict) -> str:
        """What the cross-check (its JSON) attacked, in a few words."""


def hook(family: object, name: str) -> Callable[..., Any] | None:
    """The family's hook ``name`` (a bound method), or None when it does not implement it.

    Raises
    ------
    ValueError
        For a name that is not one of :data:`HOOKS` (a typo would otherwise read as "absent").
    """
    if name not in HOOKS:
        raise ValueError(f"unknown family hook {name!r}; hooks are {', '.join(HOOKS)}")
    fn = getattr(family, name, None)
    return fn if callable(fn) else None
