"""``gainsynth report OUT/``: heatmaps, best gain sets and verdict summary of a sweep."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def report(
    out: Path = typer.Argument(..., help="A sweep directory (holds sweep.json and results.jsonl)."),
    slice_at: Optional[List[str]] = typer.Option(None, "--slice", help="NAME=VALUE: fix a swept quantity not on a heatmap's axes (nearest grid value); default: best over it. Repeatable."),
    top: int = typer.Option(10, "--top", help="Number of best gain sets listed."),
) -> None:
    """Write OUT/report.html (self-contained), OUT/report.md (+ PNGs) and OUT/results.csv."""
    from gainsynth.report import build_report

    if top < 0:
        typer.echo(f"error: --top must be >= 0, got {top}", err=True)
        raise typer.Exit(2)
    files = build_report(out, slice_at=slice_at, top=top)
    typer.echo(f"{files.n_records}/{files.n_points} points; wrote {files.html}, {files.markdown}, "
               f"{files.csv} and {len(files.figures)} figures")
    if files.projection:
        typer.echo(files.projection)
    raise typer.Exit(0)
