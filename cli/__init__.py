"""The ``gainsynth`` command line (Typer)."""
from gainsynth.cli.app import app, main

__all__ = ["app", "main"]
