"""Sweep certificate families over a grid of gains and disturbance bounds.

The package is split by job:

:mod:`gainsynth.sweep.grid`
    axes, points, the grid spec and its fingerprint;
:mod:`gainsynth.sweep.options`
    method options, normalised (defaults dropped) for the fingerprint;
:mod:`gainsynth.sweep.gridfile`
    grid files (TOML);
:mod:`gainsynth.sweep.store`
    the sweep directory: ``results.jsonl`` (append-only, ``O_APPEND`` +
    ``fsync``), ``sweep.json`` (atomic), the directory lock;
:mod:`gainsynth.sweep.evidence`
    the one call of ``certify``, the stored certificate data and the
    re-derivation of every row's verdict from it;
:mod:`gainsynth.sweep.run`
    chunks on an executor, clean stops on SIGINT / SIGTERM, the summary;
:mod:`gainsynth.sweep.progress`
    the progress bar.

The public names are re-exported here (``from gainsynth.sweep import run_sweep, GridSpec``).
"""
from __future__ import annotations

from gainsynth._toml import read_toml, toml_error_line, toml_key_line
from gainsynth.sweep.evidence import RowVerdict, certify_point, key_numbers, rederive, row_passed, row_verdicts
from gainsynth.sweep.grid import (
    DEFAULTS,
    DIMENSIONS,
    GAIN_NAMES,
    SPEC_FILE,
    STRICTLY_POSITIVE,
    Axis,
    GridSpec,
    Point,
    check_value,
    parse_axis,
    point_key,
)
from gainsynth.sweep.gridfile import GRID_FILE_KEYS, load_grid_file
from gainsynth.sweep.options import normalise_options
from gainsynth.sweep.progress import Progress
from gainsynth.sweep.run import SweepSummary, VerdictCounts, auto_chunk_size, count_verdicts, run_chunk, run_sweep
from gainsynth.sweep.store import (
    RESULTS_FILE,
    SPEC_FORMAT,
    LoadedResults,
    ResultsWriter,
    load_results,
    locked,
    prepare_out,
)

__all__ = [
    "DEFAULTS", "DIMENSIONS", "GAIN_NAMES", "GRID_FILE_KEYS", "RESULTS_FILE", "SPEC_FILE",
    "SPEC_FORMAT", "STRICTLY_POSITIVE", "Axis", "GridSpec", "LoadedResults", "Point", "Progress", "ResultsWriter",
    "RowVerdict", "SweepSummary", "VerdictCounts", "auto_chunk_size", "certify_point", "check_value",
    "count_verdicts", "key_numbers", "load_grid_file", "load_results", "locked", "normalise_options", "parse_axis",
    "point_key", "prepare_out", "read_toml", "rederive", "row_passed", "row_verdicts", "run_chunk", "run_sweep",
    "toml_error_line", "toml_key_line",
]
