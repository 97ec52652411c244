"""The disturbance signal a simulated circuit feels: the data class, the presets, and how a
``[disturbance]`` table or a run option becomes one."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gainsynth.circuit._table import Table as _Table
from gainsynth.circuit.errors import CircuitError

__all__ = ["DISTURBANCE_KINDS", "DISTURBANCE_PRESETS", "SinusoidalDisturbance", "parse_disturbance",
           "resolve_disturbance"]

#: Known disturbance kinds (TOML ``[disturbance] kind``).
DISTURBANCE_KINDS = ("sine", "constant", "none")


@dataclass(frozen=True)
class SinusoidalDisturbance:
    """Per-axis matched disturbance signal ``xi_i(t) = A_i sin(w_i t + phi_i) + b_i``.

    This is the signal the simulated vehicle feels.  It is not the bound
    assumption ``||xi|| <= L`` of the certificates (:class:`gainsynth.gains.DisturbanceBound`);
    :meth:`bound` and :meth:`rate_bound` give the ``L`` and ``L_dot`` it satisfies.

    Parameters
    ----------
    kind : {"sine", "constant", "none"}
        Family name (kept for reports).
    amplitude, frequency, phase, offset : tuple of 3 floats
        ``A`` (m/s^2), ``w`` (rad/s), ``phi`` (rad), ``b`` (m/s^2).
    name : str
        Label used in reports (preset name or ``kind``).
    """

    kind: str = "none"
    amplitude: tuple = (0.0, 0.0, 0.0)
    frequency: tuple = (0.0, 0.0, 0.0)
    phase: tuple = (0.0, 0.0, 0.0)
    offset: tuple = (0.0, 0.0, 0.0)
    name: str = ""

    def __call__(self, t):
        """Evaluate the disturbance at time(s) ``t``; returns shape ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)[..., None]
        return (np.asarray(self.amplitude) * np.sin(np.asarray(self.frequency) * t
                                                    + np.asarray(self.phase))
                + np.asarray(self.offset))

    def kernel_arrays(self):
        """``(amplitude, frequency, phase, offset)`` as float arrays for the kernel."""
        return tuple(np.asarray(v, dtype=float) for v in
                     (self.amplitude, self.frequency, self.phase, self.offset))

    def bound(self):
        """``L`` with ``||xi(t)|| <= L`` for all ``t``: ``sqrt(sum_i (|A_i| + |b_i|)^2)``.

        Attained when every axis peaks at once (the paper's 0.35 sin(3.5 t) on all
        three axes gives ``0.35 sqrt(3)``, :data:`gainsynth.gains.PAPER_L`).
        """
        return math.sqrt(sum((abs(a) + abs(b)) ** 2 for a, b in zip(self.amplitude, self.offset, strict=True)))

    def rate_bound(self):
        """``L_dot`` with ``||d xi/dt|| <= L_dot``: ``sqrt(sum_i (A_i w_i)^2)``."""
        return math.sqrt(sum((a * w) ** 2 for a, w in zip(self.amplitude, self.frequency, strict=True)))

    def describe(self):
        """JSON-serialisable description (with the bounds ``L`` and ``L_dot``)."""
        return {"name": self.name or self.kind, "kind": self.kind,
                "amplitude": list(self.amplitude), "frequency": list(self.frequency),
                "phase": list(self.phase), "offset": list(self.offset),
                "L": self.bound(), "L_dot": self.rate_bound()}


#: Named disturbances accepted by ``run_circuit(disturbance=...)`` and the CLI.
DISTURBANCE_PRESETS = {
    "paper": SinusoidalDisturbance("sine", (0.35,) * 3, (3.5,) * 3, (0.0,) * 3, (0.0,) * 3, "paper"),
    "none": SinusoidalDisturbance("none", name="none"),
}


def parse_disturbance(data, where):
    """A :class:`SinusoidalDisturbance` from a TOML ``[disturbance]`` table (errors name ``where``)."""
    table = _Table(data, where, {"kind", "name", "amplitude", "frequency", "phase", "value"})
    kind = table.choice("kind", DISTURBANCE_KINDS, required=True)
    name = table.string("name", kind)
    zero = (0.0, 0.0, 0.0)
    if kind == "sine":
        return SinusoidalDisturbance("sine", table.vector("amplitude", scalar_ok=True),
                           table.vector("frequency", scalar_ok=True),
                           table.vector("phase", zero, required=False, scalar_ok=True), zero, name)
    extra = sorted({"amplitude", "frequency", "phase"} & set(data))
    if extra:
        raise CircuitError(f"{where}: field {extra[0]!r} is not used by kind = {kind!r}")
    if kind == "constant":
        return SinusoidalDisturbance("constant", offset=table.vector("value", scalar_ok=True), name=name)
    if table.has("value"):
        raise CircuitError(f"{where}: field 'value' is not used by kind = 'none'")
    return SinusoidalDisturbance("none", name=name)


def resolve_disturbance(spec, *, where="disturbance"):
    """Turn a run option into a :class:`SinusoidalDisturbance`.

    Parameters
    ----------
    spec : SinusoidalDisturbance, str or mapping
        An object, a preset name from :data:`DISTURBANCE_PRESETS`, or a table
        in the TOML ``[disturbance]`` format.
    where : str
        Name of the option, the prefix of error messages (``"--disturbance"`` in the CLI).

    Returns
    -------
    SinusoidalDisturbance

    Raises
    ------
    CircuitError
        Unknown preset name or malformed table.
    """
    if isinstance(spec, SinusoidalDisturbance):
        return spec
    if isinstance(spec, str):
        if spec not in DISTURBANCE_PRESETS:
            raise CircuitError(f"{where}: unknown disturbance {spec!r} (known: {', '.join(DISTURBANCE_PRESETS)})")
        return DISTURBANCE_PRESETS[spec]
    if isinstance(spec, Mapping):
        return parse_disturbance(spec, where)
    raise CircuitError(f"{where}: expected a disturbance name or table, got {type(spec).__name__}")
