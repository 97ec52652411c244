"""``gainsynth simulate``: fly the aerobatic circuit and write figures and tables.

Register with ``app.command("simulate")(simulate)``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gainsynth.circuit.errors import CircuitError

__all__ = ["simulate"]


def _fail(message: str) -> None:
    typer.echo("error: " + " ".join(str(message).split()), err=True)
    raise typer.Exit(2)


def _parse_gains(text: str):
    parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
    try:
        gains = tuple(float(p) for p in parts)
    except ValueError:
        raise CircuitError(f"--gains must be four comma-separated numbers, got {text!r}") from None
    if len(gains) != 4:
        raise CircuitError(f"--gains must be four comma-separated numbers (k1,k2,k3,k4), got {text!r}")
    return gains


def simulate(
    circuit: str = typer.Option("paper", "--circuit",
                                help="Built-in circuit name ('paper') or path to a circuit TOML file."),
    out: Path = typer.Option(..., "--out",
                             help="Output directory for segments.json, table2_comparison.*, PNGs."),
    dt: Optional[float] = typer.Option(None, "--dt",
                                       help="Maximum integration step in seconds (default: the circuit's, 0.001 for 'paper')."),
    disturbance: Optional[str] = typer.Option(None, "--disturbance",
                                              help="Disturbance preset: 'paper' (0.35 sin 3.5t per axis) or 'none' (default: the circuit's)."),
    gains: Optional[str] = typer.Option(None, "--gains",
                                        help="Super-twisting gains 'k1,k2,k3,k4' (default: the circuit's, 30,1,0.5,0.001)."),
    activation_n: Optional[float] = typer.Option(None, "--activation-n",
                                                 help="n of the activation function (74) (default: the circuit's)."),
    activation: Optional[str] = typer.Option(None, "--activation",
                                             help="'exponential' (74) or 'step' switching."),
    integrators: Optional[str] = typer.Option(None, "--integrators",
                                              help="Super-twisting integrators across segments: 'reset', 'carry' or 'free-running'."),
    tolerance: float = typer.Option(0.1, "--tolerance",
                                    help="End-point tolerance (m) of the comparison with Table 2."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write the PNG figures."),
    backend: str = typer.Option("auto", "--backend", help="'auto', 'numba' or 'python'."),
) -> None:
    """Simulate an aerobatic circuit and compare segment end points with Table 2."""
    from gainsynth.circuit import run_circuit
    from gainsynth.circuit.report import compare_with_expected, write_outputs

    try:
        if not tolerance > 0:
            raise CircuitError(f"--tolerance must be positive, got {tolerance!r}")
        result = run_circuit(circuit, dt=dt, disturbance=disturbance,
                             gains=None if gains is None else _parse_gains(gains),
                             activation=activation, activation_n=activation_n,
                             integrators=integrators, backend=backend)
    except CircuitError as exc:
        _fail(str(exc))
    try:
        written = write_outputs(result, out, tolerance=tolerance, plots=plots)
    except OSError as exc:
        _fail(f"cannot write outputs to {str(out)!r}: {exc.strerror or exc}")

    rows = compare_with_expected(result, tolerance)
    typer.echo(f"circuit {result.circuit.name!r} ({result.circuit.source}): "
               f"{len(result.segments)} segments, t = {result.t[0]:g}..{result.t[-1]:g} s, "
               f"{result.t.size - 1} steps (dt <= {result.options.dt:g} s), "
               f"kernel {result.elapsed * 1e3:.1f} ms [{result.options.backend}]")
    if rows:
        worst = max(rows, key=lambda r: r["distance"])
        passed = sum(r["passed"] for r in rows)
        typer.echo(f"end points vs Table 2: {passed}/{len(rows)} within {tolerance:g} m; worst "
                   f"segment {worst['index']} ({worst['name']}): {worst['distance']:.3f} m")
    else:
        typer.echo("no published end points in this circuit: comparison skipped")
    typer.echo(f"wrote {len(written)} files to {out}")
