"""Aerobatic circuit simulator (Mathematics 2024, 12(7), 1047, Sections 2, 4, 5).

A point-mass UAV flies a sequence of segments, each on its own sliding surface
((12) straight line, (16) Hopf looping / spiral, (29) Viviani eight) under a
vector super-twisting controller (42)-(43), switched by (73)-(74).

Public API
----------
load_circuit, run_circuit, CircuitResult, write_outputs, compare_with_expected,
CircuitError, CircuitDivergedError, SinusoidalDisturbance and the surface classes of
:mod:`gainsynth.circuit.surfaces`.

Every name is loaded on first use (PEP 562): ``import gainsynth.circuit.errors``
imports neither numpy nor numba, the compiled kernel is imported by the first
:func:`run_circuit`, and matplotlib by the first figure.
"""
from __future__ import annotations

import importlib
from typing import Any

#: Public name -> submodule that defines it.
_EXPORTS = {
    "CircuitError": "errors",
    "CircuitDivergedError": "errors",
    "Circuit": "spec",
    "Segment": "spec",
    "SinusoidalDisturbance": "spec",
    "DISTURBANCE_PRESETS": "spec",
    "builtin_circuits": "spec",
    "load_circuit": "spec",
    "parse_circuit": "spec",
    "resolve_disturbance": "spec",
    "SlidingSurface": "surfaces",
    "LogarithmicLineSurface": "surfaces",
    "HopfSurface": "surfaces",
    "VivianiSurface": "surfaces",
    "CircuitResult": "circuit",
    "RunOptions": "circuit",
    "SegmentRecord": "circuit",
    "run_circuit": "circuit",
    "write_outputs": "report",
    "compare_with_expected": "report",
    "comparison_markdown": "report",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gainsynth.circuit' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"gainsynth.circuit.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
