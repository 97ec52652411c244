"""``gainsynth sweep``: certify every point of a grid of gains / disturbance bounds."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


_RANGE_HELP = "a number, a:b:n (n linear points), a:b:logn (n log-spaced points) or a,b,c"


def sweep(
    k1: Optional[str] = typer.Option(None, "--k1", help=f"k1: {_RANGE_HELP}."),
    k2: Optional[str] = typer.Option(None, "--k2", help=f"k2: {_RANGE_HELP}."),
    k3: Optional[str] = typer.Option(None, "--k3", help=f"k3: {_RANGE_HELP}."),
    k4: Optional[str] = typer.Option(None, "--k4", help=f"k4: {_RANGE_HELP}."),
    L: Optional[str] = typer.Option(None, "--L", help=f"Disturbance bound ||xi|| <= L: {_RANGE_HELP}."),
    L_dot: Optional[str] = typer.Option(None, "--L-dot", help=f"Bound ||xi'|| <= L_dot: {_RANGE_HELP}."),
    grid: Optional[Path] = typer.Option(None, "--grid", help="TOML grid file (k1..k4, L, L_dot, methods, [options]); command-line ranges override it."),
    out: Path = typer.Option(..., "--out", "-o", help="Output directory (results.jsonl, sweep.json, report)."),
    method: Optional[List[str]] = typer.Option(None, "--method", "-m", help="prop1, ellipsoid, finite-time or all (repeatable; default all)."),
    require: Optional[str] = typer.Option(None, "--require", help="Method whose verdict marks a point as passed (default ellipsoid)."),
    gamma: Optional[float] = typer.Option(None, "--gamma", help="Proposition 1's gamma (default 1)."),
    beta: Optional[float] = typer.Option(None, "--beta", help="Proposition 1's beta (default 1)."),
    minimise: Optional[str] = typer.Option(None, "--minimise", help="Ellipsoid objective: S or Z (default S)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the sweep in OUT (refused if OUT holds a different grid)."),
    executor: str = typer.Option("process", "--executor", help="process (local worker processes), dask, or inline."),
    workers: Optional[int] = typer.Option(None, "--workers", "-j", help="Worker processes (default min(2, CPUs))."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (default: a LocalCluster)."),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="Points per task (default: about 4 tasks per worker, at most 32)."),
    progress: Optional[bool] = typer.Option(None, "--progress/--no-progress", help="Progress bar (default: on when stderr is a terminal and CI is unset)."),
    report: bool = typer.Option(True, "--report/--no-report", help="Write the report when the sweep completes."),
) -> None:
    """Certify a grid of gains; results stream to OUT/results.jsonl (resumable), then a report."""
    from gainsynth.errors import BadInputError
    from gainsynth.sweep import GridSpec, load_grid_file, run_sweep

    file_cfg: dict = {"ranges": {}}
    if grid is not None:
        file_cfg = load_grid_file(grid)
    ranges = dict(file_cfg["ranges"])
    for name, value in (("k1", k1), ("k2", k2), ("k3", k3), ("k4", k4), ("L", L), ("L_dot", L_dot)):
        if value is not None:
            ranges[name] = value
    methods = method or file_cfg.get("methods") or ["all"]
    options = dict(file_cfg.get("options", {}))
    for name, value in (("gamma", gamma), ("beta", beta)):
        if value is not None:
            options[name] = value
    if minimise is not None:
        if minimise.upper() not in ("S", "Z"):
            _fail(f"--minimise must be S or Z, got {minimise!r}")
        options["minimise"] = minimise.upper()
    if chunk_size is not None and chunk_size < 1:
        _fail(f"--chunk-size must be >= 1, got {chunk_size}")
    spec = GridSpec.build(ranges, methods, require or file_cfg.get("require"), options)
    swept = ", ".join(f"{a.name}[{len(a.values)}]" for a in spec.swept) or "nothing"
    try:
        summary = run_sweep(spec, out, resume=resume, executor=executor, workers=workers,
                            scheduler=scheduler, chunk_size=chunk_size, progress=progress)
    except BadInputError:
        raise
    except Exception as exc:  # noqa: BLE001 - a failed worker/cluster: one line, results kept
        _fail(f"sweep stopped: {type(exc).__name__}: {exc}; everything recorded so far is in "
              f"{out}/results.jsonl and --resume continues", 1)
    done = summary.already_done + summary.computed
    if summary.interrupted:
        typer.echo(f"error: interrupted: {done}/{summary.n_points} points recorded in {out}; "
                   "rerun with --resume to continue", err=True)
        raise typer.Exit(130)
    plural = "s" if summary.n_points != 1 else ""
    line = (f"sweep over {swept}: {summary.n_points} point{plural}, {summary.computed} computed now"
            + (f", {summary.already_done} resumed" if summary.already_done else "")
            + (f" ({summary.rate:.1f} points/s on {summary.executor})" if summary.computed else "")
            + (", torn last line dropped and recomputed" if summary.torn_line_dropped else ""))
    typer.echo(line)
    if report:
        from gainsynth.report import build_report
        files = build_report(out)
        typer.echo(f"report: {files.html} ({len(files.figures)} figures), {files.markdown}, {files.csv}")
    raise typer.Exit(0)
