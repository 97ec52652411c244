"""gainsynth: checkable stability certificates for the vector super-twisting loop.

The pipeline reads one way::

    closed_loop -> symbolic (decomposition) -> families (LMI family) -> solve
    -> verify -> simulation (cross-check) -> report

Everything is importable without the CLI (``gainsynth.cli``).
"""

__version__ = "0.1.0"
