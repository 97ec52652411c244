"""Closed-loop simulation of (44) and the adversarial cross-check of certificates.

Modules (imports form a DAG; none imports numba at import time):

* :mod:`~gainsynth.simulation.sliding` — :func:`simulate`, the batched fixed-step integrator;
* :mod:`~gainsynth.simulation.kinds`, :mod:`~gainsynth.simulation.steps`,
  :mod:`~gainsynth.simulation.lyapunov` — the formulas (disturbance kinds, implicit step, V),
  written once and shared by the NumPy path and the compiled kernel
  (:mod:`~gainsynth.simulation._kernels`, loaded on the first numba simulation);
* :mod:`~gainsynth.simulation.disturbances` — disturbance specs, registry and library;
* :mod:`~gainsynth.simulation.adversary` — derivative-free adversary search;
* :mod:`~gainsynth.simulation.crosscheck` — :func:`cross_check` of a :class:`CertifiedBounds`;
* :mod:`~gainsynth.simulation.finite_time_check` — :func:`cross_check_finite_time` of a
  :class:`FiniteTimeClaim`.
"""
from gainsynth.simulation.claims import CertifiedBounds, CrossCheckResult, FiniteTimeClaim, raise_on_violation
from gainsynth.simulation.crosscheck import cross_check
from gainsynth.simulation.finite_time_check import cross_check_finite_time
from gainsynth.simulation.sliding import SimulationResult, simulate

__all__ = ["CertifiedBounds", "CrossCheckResult", "FiniteTimeClaim", "cross_check", "cross_check_finite_time",
           "raise_on_violation", "SimulationResult", "simulate"]
