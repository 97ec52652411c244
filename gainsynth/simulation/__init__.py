"""Closed-loop simulation of (44) and the adversarial cross-check of certificates.

* :mod:`gainsynth.simulation.sliding` — batched fixed-step integrator (implicit gain terms).
* :mod:`gainsynth.simulation.disturbances` — disturbance library, registry, adversary search.
* :mod:`gainsynth.simulation.crosscheck` — :func:`cross_check` of a :class:`CertifiedBounds`.
"""
from gainsynth.simulation.crosscheck import CertifiedBounds, CrossCheckResult, cross_check, raise_on_violation
from gainsynth.simulation.sliding import SimulationResult, simulate

__all__ = ["CertifiedBounds", "CrossCheckResult", "cross_check", "raise_on_violation",
           "SimulationResult", "simulate"]
