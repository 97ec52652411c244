"""``gainsynth check gains.toml``: CI gate that re-certifies named gain sets."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def check(
    file: Path = typer.Argument(..., help="TOML file of [[gainset]] tables (name, k, L, bounds, require)."),
    junit: Optional[Path] = typer.Option(None, "--junit", help="Also write JUnit XML (one test case per gain set)."),
    min_margin: Optional[float] = typer.Option(None, "--min-margin", help="Least float re-check slack (min_float_slack) the required certificate must have, for every gain set (overrides the file's top-level min_margin)."),
) -> None:
    """Re-certify every gain set; exit 0 if all hold, 1 if any fails (named, with why), 2 on a malformed file."""
    from gainsynth.check import junit_xml, load_check_file, run_checks

    if min_margin is not None and not min_margin >= 0:
        typer.echo(f"error: --min-margin must be >= 0, got {min_margin}", err=True)
        raise typer.Exit(2)
    if junit is not None:
        parent = junit.expanduser().resolve().parent
        if not parent.is_dir():
            typer.echo(f"error: cannot write --junit {junit}: directory {parent} does not exist", err=True)
            raise typer.Exit(2)
    specs, top = load_check_file(file)
    margin = min_margin if min_margin is not None else top.get("min_margin")
    results = run_checks(specs, min_margin=margin, on_result=lambda r: typer.echo(r.summary()))
    failed = [r for r in results if not r.passed]
    if junit is not None:
        try:
            junit_xml(results, suite=f"gainsynth check {file.name}").write(junit, encoding="utf-8",
                                                                          xml_declaration=True)
        except OSError as exc:
            typer.echo(f"error: cannot write --junit {junit}: {exc.strerror or exc}", err=True)
            raise typer.Exit(2)
    if failed:
        typer.echo(f"{len(failed)} of {len(results)} gain sets failed: {', '.join(r.spec.name for r in failed)}",
                   err=True)
        raise typer.Exit(1)
    typer.echo(f"all {len(results)} gain sets hold")
    raise typer.Exit(0)
