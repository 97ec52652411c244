"""Typer application: one sub-command per user job.

Exit codes: 0 success / certified, 1 not certified (infeasible or unknown)
or a failed check, 2 bad input.  Errors are one line on stderr, never a
traceback.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import List, Optional

import typer

from gainsynth.errors import BadInputError, GainsynthError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Checkable stability certificates for super-twisting gains.")


def fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


@app.callback()
def _root() -> None:
    """gainsynth: certify, explain, simulate, sweep, check."""


def _gains(k):
    from gainsynth.gains import Gains
    if k is None:
        fail("give the four gains: --k K1 K2 K3 K4")
    given = [v for v in k if not str(v).startswith("--")]
    if len(given) < 4:
        fail(f"--k needs four numbers k1 k2 k3 k4, got {len(given)}")
    return Gains.from_sequence(k)


def _disturbance(L, L_dot):
    from gainsynth.gains import Disturbance
    return Disturbance.with_defaults(L, L_dot)


@app.command()
def certify(
    k: Optional[tuple[str, str, str, str]] = typer.Option(None, "--k", help="Gains k1 k2 k3 k4 (k1, k3 > 0; k2, k4 >= 0)."),
    method: List[str] = typer.Option(["all"], "--method", "-m", help="prop1, ellipsoid, finite-time or all (repeatable)."),
    require: Optional[str] = typer.Option(None, "--require", help="Method that decides the exit code (default ellipsoid, or the only method run)."),
    gamma: float = typer.Option(1.0, "--gamma", help="Proposition 1's decay rate gamma > 0."),
    beta: float = typer.Option(1.0, "--beta", help="Proposition 1's beta > 0."),
    L: Optional[float] = typer.Option(None, "--L", help="Disturbance bound ||xi|| <= L (default: paper's 0.35*sqrt(3))."),
    L_dot: Optional[float] = typer.Option(None, "--L-dot", help="Bound ||xi'|| <= L_dot (default: paper's 0.35*3.5*sqrt(3))."),
    minimise: str = typer.Option("S", "--minimise", help="Ellipsoid objective: S or Z."),
    x0: Optional[tuple[float, float, float, float, float, float]] = typer.Option(
        None, "--x0", help="Initial state S1 S2 S3 Z1 Z2 Z3: entry time into the ellipsoid, finite-time T bound."),
    solver: Optional[str] = typer.Option(None, "--prop1-solver", help="Also pose Prop. 1 to CLARABEL or SCS and show why its answer is rejected."),
    no_sim: bool = typer.Option(False, "--no-sim", help="Skip the quick adversarial cross-check."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    save: Optional[Path] = typer.Option(None, "--save", help="Write a certificate file (re-check it with `gainsynth verify`)."),
) -> None:
    """Certify gains: Proposition 1 (as printed), the attractive ellipsoid, finite-time convergence."""
    from gainsynth.certify import certify as run_certify
    from gainsynth.certify import resolve_methods

    gains = _gains(k)
    dist = _disturbance(L, L_dot)
    if minimise.upper() not in ("S", "Z"):
        fail(f"--minimise must be S or Z, got {minimise!r}")
    names = resolve_methods(method)
    if require is None and len(names) == 1:
        require = names[0]
    options = {"gamma": gamma, "beta": beta, "minimise": minimise.upper()}
    if x0 is not None:
        if not all(math.isfinite(v) for v in x0):
            fail(f"--x0 must be finite, got {list(x0)}")
        options["x0"] = tuple(float(v) for v in x0)
    if solver:
        options["solver"] = solver.upper()
    if save is not None:
        _check_writable(save)
    report = run_certify(gains, dist, methods=names, require=require, options=options,
                         cross_check=not no_sim)
    if save is not None:
        from gainsynth.certfile import save_certificate
        save_certificate(report, save)
    if as_json:
        typer.echo(json.dumps(report.to_json(), allow_nan=False, default=_json_default))
    else:
        from gainsynth.cli.render import certify_text
        typer.echo(certify_text(report))
        if save is not None:
            typer.echo(f"certificate written to {save}")
    if report.cross_check is not None and report.cross_check.to_json().get("violations"):
        raise typer.Exit(1)
    raise typer.Exit(0 if report.passed else 1)


def _json_default(o):
    try:
        import numpy as np
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return str(o)


def _check_writable(path: Path) -> None:
    parent = path.expanduser().resolve().parent
    if not parent.is_dir():
        fail(f"cannot write {path}: directory {parent} does not exist")


@app.command()
def explain(
    method: str = typer.Argument("prop1", help="Method to explain (prop1)."),
    k: Optional[tuple[str, str, str, str]] = typer.Option(("30", "1", "0.5", "0.001"), "--k", help="Gains to substitute."),
    gamma: float = typer.Option(1.0, "--gamma"),
    beta: float = typer.Option(1.0, "--beta"),
    L: Optional[float] = typer.Option(None, "--L"),
    L_dot: Optional[float] = typer.Option(None, "--L-dot"),
) -> None:
    """Print the derivation and the proof with your gains substituted."""
    from gainsynth.certify import family, resolve_methods
    from gainsynth.gains import positive

    positive("gamma", gamma)
    positive("beta", beta)
    name = resolve_methods(method)[0]
    typer.echo(family(name).explain(_gains(k), _disturbance(L, L_dot), gamma=gamma, beta=beta))


@app.command()
def verify(
    certificate: Path = typer.Argument(..., help="A file written by `gainsynth certify --save`."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Re-check a certificate file exactly, without any solver (exit 0 valid, 1 not)."""
    from gainsynth.certfile import verify_file

    res = verify_file(certificate)
    if as_json:
        typer.echo(json.dumps(res))
    else:
        for name, m in res["methods"].items():
            state = ("valid" if m.get("passed") else "INVALID") if m.get("checked") else "not checkable"
            typer.echo(f"{name:<12} {m.get('verdict'):<11} {state}: {m.get('detail')}")
        for p in res["problems"]:
            typer.echo(f"problem: {p}")
        typer.echo("certificate valid" if res["passed"] else "certificate NOT valid")
    raise typer.Exit(0 if res["passed"] else 1)


def _register_optional() -> None:
    """Commands living in their own modules."""
    import importlib
    for mod, names in (("gainsynth.cli.simulate", ("simulate",)), ("gainsynth.cli.sweep", ("sweep",)),
                       ("gainsynth.cli.report", ("report",)), ("gainsynth.cli.check", ("check",)),
                       ("gainsynth.cli.search", ("search",))):
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # module not written yet
            if exc.name != mod:
                raise
            continue
        for n in names:
            app.command(n)(getattr(m, n))


_register_optional()


# Typer vendors its own click; find its exception base without private imports.
_ClickException = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors, exit 2 on bad input."""
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="gainsynth")
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        sys.exit(130)
    except _ClickException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            typer.echo(exc.ctx.get_help() if getattr(exc, "ctx", None) else str(exc))
            sys.exit(0)
        param = getattr(exc, "param", None)
        where = f"{param.opts[0] if getattr(param, 'opts', None) else getattr(param, 'name', '')}: " if param else ""
        typer.echo(f"error: {where}{exc.format_message()}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("error: interrupted", err=True)
        sys.exit(130)
    except BadInputError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except GainsynthError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
    sys.exit(rv if isinstance(rv, int) else 0)
