"""Circuit runner: point mass (1), one STVSMC (42)-(43) per segment, switching (73)-(74).

Example
-------
>>> from gainsynth.circuit import run_circuit
>>> result = run_circuit("paper", dt=1e-3)
>>> [round(float(x), 1) for x in result.segments[0].end]
[0.0, 0.0, 5.0]
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gainsynth.circuit import _kernel
from gainsynth.circuit.errors import CircuitError
from gainsynth.circuit.spec import (
    ACTIVATIONS,
    INTEGRATOR_MODES,
    TIME_ORIGINS,
    Circuit,
    Disturbance,
    load_circuit,
    resolve_disturbance,
)

__all__ = ["BACKENDS", "RunOptions", "SegmentRecord", "CircuitResult", "run_circuit",
           "load_circuit"]

#: Integration back ends: ``"auto"`` picks numba when it is installed.
BACKENDS = ("auto", "numba", "python")


@dataclass(frozen=True)
class RunOptions:
    """The resolved options of one run (circuit defaults overridden by arguments).

    Attributes
    ----------
    gains : tuple of 4 floats
        ``(k1, k2, k3, k4)`` of (43).
    dt : float
        Maximum step; each segment uses ``ceil(T_m / dt)`` equal steps so that
        segment boundaries fall on samples.
    activation : {"exponential", "step"}
        Switching weight: ``1 - g_m(t)`` of (74), or 1 inside the segment.
    activation_n : float
        ``n`` of (74).
    integrators : {"reset", "carry", "free-running"}
        ``Z`` handling (see ``docs/circuit.md``).
    disturbance : Disturbance
        Matched disturbance.
    time_origin : {"segment", "circuit"} or None
        Overrides every time-dependent segment's ``time_origin`` when not None.
    backend : str
        Back end actually used (``"numba"`` or ``"python"``).
    """

    gains: tuple
    dt: float
    activation: str
    activation_n: float
    integrators: str
    disturbance: Disturbance
    time_origin: str | None
    backend: str

    def describe(self):
        """JSON-serialisable description."""
        return {"gains": list(self.gains), "dt": self.dt, "activation": self.activation,
                "activation_n": self.activation_n, "integrators": self.integrators,
                "disturbance": self.disturbance.describe(), "time_origin": self.time_origin,
                "backend": self.backend}


@dataclass(frozen=True)
class SegmentRecord:
    """What happened in one segment.

    Attributes
    ----------
    index : int
        0-based segment index (``S_index`` of Table 1).
    name, surface : str
        Segment label and surface kind.
    t0, t1 : float
        Activation interval.
    start, end : ndarray, shape (3,)
        Vehicle position at ``t0`` and ``t1``.
    reference : ndarray, shape (3,)
        Reference point actually used.
    expected_start, expected_end : ndarray or None
        Published positions (Table 2) if the circuit lists them.
    reach_time : float or None
        Time after ``t0`` at which ``||S||`` first dropped below the reach
        tolerance (None if it never did).
    sliding_rms : float or None
        RMS of ``||S||`` from ``reach_time`` to ``t1`` (this includes the
        fade-out of the controller at the end of the segment by (74)).
    steps : int
        Number of integration steps in the segment.
    """

    index: int
    name: str
    surface: str
    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    reference: np.ndarray
    expected_start: np.ndarray | None
    expected_end: np.ndarray | None
    reach_time: float | None
    sliding_rms: float | None
    steps: int

    @property
    def end_deviation(self):
        """Distance (m) between ``end`` and ``expected_end`` (None if not published)."""
        if self.expected_end is None:
            return None
        return float(np.linalg.norm(self.end - self.expected_end))

    @property
    def start_deviation(self):
        """Distance (m) between ``start`` and ``expected_start`` (None if not published)."""
        if self.expected_start is None:
            return None
        return float(np.linalg.norm(self.start - self.expected_start))

    def to_dict(self):
        """JSON-serialisable dictionary."""
        def lst(v):
            return None if v is None else [float(x) for x in v]
        return {"index": self.index, "name": self.name, "surface": self.surface,
                "t0": self.t0, "t1": self.t1, "start": lst(self.start), "end": lst(self.end),
                "reference": lst(self.reference), "expected_start": lst(self.expected_start),
                "expected_end": lst(self.expected_end), "end_deviation": self.end_deviation,
                "reach_time": self.reach_time, "sliding_rms": self.sliding_rms,
                "steps": self.steps}


@dataclass
class CircuitResult:
    """Time histories of one circuit run.

    All histories are sampled at the ``N + 1`` instants ``t`` (segment
    boundaries included).  At a boundary the sample belongs to the segment that
    starts there.

    Attributes
    ----------
    circuit : Circuit
        The circuit flown.
    options : RunOptions
        Resolved run options.
    t : ndarray, shape (N+1,)
        Sample times.
    positions, velocities : ndarray, shape (N+1, 3)
        Vehicle state.
    errors : ndarray, shape (N+1, 3)
        Position error with respect to the active segment's reference point.
    controls : ndarray, shape (N+1, 3)
        Applied control ``u_bar`` of (73), held over the following step.
    sliding : ndarray, shape (N+1, 3)
        Active segment's sliding variable ``S``.
    integrators : ndarray, shape (N+1, 3)
        Active controller's super-twisting integrator ``Z``.
    segment_index : ndarray of int, shape (N+1,)
        Active segment at each sample.
    segments : list of SegmentRecord
        Per-segment summary.
    elapsed : float
        Wall time of the integration kernel (s), excluding numba's one-off
        compilation / cache load.
    """

    circuit: Circuit
    options: RunOptions
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    errors: np.ndarray
    controls: np.ndarray
    sliding: np.ndarray
    integrators: np.ndarray
    segment_index: np.ndarray
    segments: list = field(default_factory=list)
    elapsed: float = 0.0

    @property
    def disturbances(self):
        """Disturbance ``xi(t)`` at the samples, shape ``(N+1, 3)`` (computed on demand)."""
        return self.options.disturbance(self.t)

    @property
    def references(self):
        """Reference point of each segment, shape ``(n_segments, 3)``."""
        return np.array([s.reference for s in self.segments])

    def segment_samples(self, index):
        """Slice of the samples of segment ``index`` including its end point."""
        first = int(np.searchsorted(self.segment_index, index, side="left"))
        last = int(np.searchsorted(self.segment_index, index, side="right"))
        return slice(first, min(last + 1, self.t.size))

    def worst_end_deviation(self):
        """Largest end-point deviation from the published values (None if none published)."""
        values = [s.end_deviation for s in self.segments if s.end_deviation is not None]
        return max(values) if values else None


def _choose_backend(backend):
    if backend not in BACKENDS:
        raise CircuitError(f"unknown backend {backend!r} (known: {', '.join(BACKENDS)})")
    if backend == "numba" and not _kernel.HAVE_NUMBA:
        raise CircuitError("backend 'numba' requested but numba is not installed")
    if backend == "auto":
        return "numba" if _kernel.HAVE_NUMBA else "python"
    return backend


def _steps_per_segment(circuit, dt):
    return np.array([max(1, int(math.ceil((s.t1 - s.t0) / dt - 1e-9))) for s in circuit.segments],
                    dtype=np.int64)


def run_circuit(circuit="paper", *, gains=None, dt=None, activation=None, activation_n=None,
                integrators=None, disturbance=None, time_origin=None, backend="auto",
                reach_tolerance=1e-2):
    """Fly a circuit with one super-twisting controller per segment.

    The closed loop is the point mass (1), ``p'' = u_bar + xi``, with
    ``u_bar = sum_m (1 - g_m(t)) u_m`` (73)-(74) and ``u_m = -a_m(e, t) + v_m``
    (42)-(43) built on segment ``m``'s surface.

    Parameters
    ----------
    circuit : Circuit, str or path
        A circuit, a built-in name (``"paper"``) or a TOML file.
    gains : sequence of 4 floats, optional
        ``(k1, k2, k3, k4)``; default: the circuit's (paper: ``(30, 1, 0.5, 0.001)``).
    dt : float, optional
        Maximum integration step (s); default: the circuit's (paper: ``1e-3``).
    activation : {"exponential", "step"}, optional
        Switching weight; default: the circuit's (paper: ``"exponential"``, (74)).
    activation_n : float, optional
        ``n`` of (74); default: the circuit's (paper: 20).
    integrators : {"reset", "carry", "free-running"}, optional
        Super-twisting integrator handling; default: the circuit's (``"reset"``).
    disturbance : Disturbance, str or mapping, optional
        Preset name (``"paper"``, ``"none"``), object, or TOML-style table;
        default: the circuit's.
    time_origin : {"segment", "circuit"}, optional
        Override the time origin of every time-dependent surface.
    backend : {"auto", "numba", "python"}
        Integration kernel.
    reach_tolerance : float
        ``||S||`` threshold used for :attr:`SegmentRecord.reach_time`.

    Returns
    -------
    CircuitResult

    Raises
    ------
    CircuitError
        Bad circuit or option (``dt <= 0``, unknown disturbance, ...).
    """
    circuit = load_circuit(circuit)
    changes = {}
    if gains is not None:
        gains = tuple(gains)
        changes["gains"] = gains
    if dt is not None:
        changes["dt"] = dt
    if activation is not None:
        changes["activation"] = activation
    if activation_n is not None:
        changes["activation_n"] = activation_n
    if integrators is not None:
        changes["integrators"] = integrators
    if disturbance is not None:
        changes["disturbance"] = resolve_disturbance(disturbance)
    if changes:
        circuit = circuit.with_options(**changes)
    if time_origin is not None and time_origin not in TIME_ORIGINS:
        raise CircuitError(f"time_origin must be one of {', '.join(TIME_ORIGINS)}, got {time_origin!r}")
    assert circuit.activation in ACTIVATIONS and circuit.integrators in INTEGRATOR_MODES
    used_backend = _choose_backend(backend)
    options = RunOptions(gains=tuple(float(g) for g in circuit.gains), dt=float(circuit.dt),
                         activation=circuit.activation, activation_n=float(circuit.activation_n),
                         integrators=circuit.integrators, disturbance=circuit.disturbance,
                         time_origin=time_origin, backend=used_backend)

    segs = circuit.segments
    nseg = len(segs)
    nsteps = _steps_per_segment(circuit, options.dt)
    n_samples = int(nsteps.sum()) + 1
    kinds = np.array([s.surface.code for s in segs], dtype=np.int64)
    params = np.array([s.surface.kernel_parameters() for s in segs], dtype=float)
    ref_rule = np.array([_kernel.REFERENCE_CODES[s.reference_from] for s in segs], dtype=np.int64)
    refs_in = np.array([s.reference if s.reference is not None else (0.0, 0.0, 0.0) for s in segs],
                       dtype=float)
    offsets = np.array([s.reference_offset for s in segs], dtype=float)
    t0s = np.array([s.t0 for s in segs], dtype=float)
    t1s = np.array([s.t1 for s in segs], dtype=float)
    time_from_segment = np.array([(time_origin or s.time_origin) == "segment" for s in segs],
                                 dtype=np.int64)
    amp, omega, phase, offset = options.disturbance.kernel_arrays()
    out = {name: np.zeros((n_samples, 3)) for name in
           ("positions", "velocities", "errors", "controls", "sliding", "integrators")}
    out_t = np.zeros(n_samples)
    out_seg = np.zeros(n_samples, dtype=np.int64)
    refs_out = np.zeros((nseg, 3))
    args = (kinds, params, ref_rule, refs_in, offsets, t0s, t1s, nsteps, time_from_segment,
            np.asarray(circuit.initial_position, float), np.asarray(circuit.initial_velocity, float),
            np.asarray(options.gains, float), _kernel.ACTIVATION_CODES[options.activation],
            options.activation_n, _kernel.INTEGRATOR_CODES[options.integrators],
            amp, omega, phase, offset,
            out_t, out["positions"], out["velocities"], out["errors"], out["controls"],
            out["sliding"], out["integrators"], out_seg, refs_out)
    kernel = _kernel.integrate_circuit if used_backend == "numba" else _kernel.integrate_circuit_python
    if used_backend == "numba":
        _kernel.warm_up()
    started = time.perf_counter()
    kernel(*args)
    elapsed = time.perf_counter() - started

    boundaries = np.concatenate([[0], np.cumsum(nsteps)])
    sliding_norm = np.sqrt(np.einsum("ij,ij->i", out["sliding"], out["sliding"]))
    records = []
    for m, seg in enumerate(segs):
        first, last = int(boundaries[m]), int(boundaries[m + 1])
        inside = sliding_norm[first:last]
        below = np.flatnonzero(inside <= reach_tolerance)
        if below.size:
            reach_index = first + int(below[0])
            reach_time = float(out_t[reach_index] - seg.t0)
            sliding_rms = float(np.sqrt(np.mean(sliding_norm[reach_index:last] ** 2)))
        else:
            reach_time = sliding_rms = None
        records.append(SegmentRecord(
            index=m, name=seg.name, surface=seg.surface.kind, t0=seg.t0, t1=seg.t1,
            start=out["positions"][first].copy(), end=out["positions"][last].copy(),
            reference=refs_out[m].copy(),
            expected_start=None if seg.expected_start is None else np.array(seg.expected_start),
            expected_end=None if seg.expected_end is None else np.array(seg.expected_end),
            reach_time=reach_time, sliding_rms=sliding_rms, steps=int(nsteps[m])))
    return CircuitResult(circuit=circuit, options=options, t=out_t, segment_index=out_seg,
                         segments=records, elapsed=elapsed, **out)
