"""gainsynth: checkable stability certificates for the vector super-twisting loop.

The pipeline reads one way::

    closed_loop -> symbolic (decomposition) -> families (LMI family) -> solve
    -> verify -> simulation (cross-check) -> report

Everything is importable without the CLI (``gainsynth.cli``).
"""
from __future__ import annotations

from pathlib import Path as _Path

__version__ = "0.1.0"

# The Typer app lives in the top-level folder ``cli/`` of the source tree and is installed
# as ``gainsynth/cli`` (pyproject's package-dir).  Run from a source checkout (tests, a
# plain ``pip install .`` next to the checkout, a git worktree) this package is the source
# folder, which has no ``cli/``: let ``gainsynth.cli`` resolve to the checkout's ``cli/``.
_here = _Path(__file__).resolve().parent
if not (_here / "cli").is_dir() and (_here.parent / "cli" / "app.py").is_file():
    __path__.append(str(_here.parent))  # type: ignore[name-defined]  # noqa: F821
del _here
