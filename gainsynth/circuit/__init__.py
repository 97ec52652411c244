"""Aerobatic circuit simulator (Mathematics 2024, 12(7), 1047, Sections 2, 4, 5).

A point-mass UAV flies a sequence of segments, each on its own sliding surface
((12) straight line, (16) Hopf looping / spiral, (29) Viviani eight) under a
vector super-twisting controller (42)-(43), switched by (73)-(74).

Public API
----------
load_circuit, run_circuit, CircuitResult, write_outputs, compare_with_expected,
CircuitError, and the surface classes of :mod:`gainsynth.circuit.surfaces`.
"""
from gainsynth.circuit.errors import CircuitError
from gainsynth.circuit.spec import (
    DISTURBANCE_PRESETS,
    Circuit,
    Disturbance,
    Segment,
    builtin_circuits,
    load_circuit,
    parse_circuit,
    resolve_disturbance,
)
from gainsynth.circuit.surfaces import (
    HopfSurface,
    LogarithmicLineSurface,
    SlidingSurface,
    VivianiSurface,
)
from gainsynth.circuit.circuit import CircuitResult, RunOptions, SegmentRecord, run_circuit


def __getattr__(name):  # report/plots import matplotlib: load them lazily
    if name in ("write_outputs", "compare_with_expected", "comparison_markdown"):
        from gainsynth.circuit import report
        return getattr(report, name)
    raise AttributeError(f"module 'gainsynth.circuit' has no attribute {name!r}")


__all__ = [
    "CircuitError",
    "Circuit",
    "Segment",
    "Disturbance",
    "DISTURBANCE_PRESETS",
    "builtin_circuits",
    "load_circuit",
    "parse_circuit",
    "resolve_disturbance",
    "SlidingSurface",
    "LogarithmicLineSurface",
    "HopfSurface",
    "VivianiSurface",
    "CircuitResult",
    "RunOptions",
    "SegmentRecord",
    "run_circuit",
    "write_outputs",
    "compare_with_expected",
    "comparison_markdown",
]
