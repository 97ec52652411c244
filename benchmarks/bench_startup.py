"""Fresh-process start-up: ``gainsynth --help`` and ``certify --no-sim`` (all methods), side by side.

    python benchmarks/bench_startup.py [--runs 7] [--base /tmp/gs-base]

Each run is a new interpreter (``python -c "from gainsynth.cli import main; main()" ...``) started
in the checkout under test, so the package imports from that checkout.  The two trees are run
interleaved (base, new, base, new, ...) so machine load hits both alike; the table gives the
median and the ratio base / new.  ``--base`` is a checkout of main (e.g. ``git worktree add
/tmp/gs-base 95bb407``); without it only this tree is timed.  Also lists, for this tree, the
heavy modules each command imports (``cvxpy``, ``scs``, ``numba``, ``sympy``, ``scipy``).
"""
from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
COMMANDS = {
    "--help": ["--help"],
    "certify --no-sim": ["certify", "--k", "30", "1", "0.5", "0.001", "--no-sim"],
    "certify --no-sim (finite-time LMI)": ["certify", "--k", "30", "1", "3", "0.5", "--no-sim"],
}
HEAVY = ("cvxpy", "scs", "numba", "sympy", "scipy", "matplotlib", "dask")


def run_once(tree: Path, args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from gainsynth.cli import main; main()", *args], cwd=tree, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t


def heavy_imports(tree: Path, args: list[str]) -> list[str]:
    code = (f"import sys\nfrom gainsynth.cli import main\ntry:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)\n")
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
    return out.stderr.strip().splitlines()[-1].split() if out.stderr.strip() else []


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--base", type=Path, default=None, help="checkout of main to compare with")
    args = ap.parse_args(argv)
    trees = [("base", args.base)] if args.base else []
    trees.append(("new", HERE))
    print("command:", " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    print(f"load average (1, 5, 15 min): {os.getloadavg()}; {args.runs} fresh processes per cell, interleaved")
    for label, cmd in COMMANDS.items():
        run_once(HERE, cmd)                       # warm the OS file cache and the on-disk compile cache
        if args.base:
            run_once(args.base, cmd)
        times: dict = {t: [] for t, _ in trees}
        for _ in range(args.runs):
            for t, tree in trees:
                times[t].append(run_once(tree, cmd))
        med = {t: statistics.median(v) for t, v in times.items()}
        cells = "  ".join(f"{t} {med[t]:.3f} s (min {min(times[t]):.3f})" for t, _ in trees)
        ratio = f"  ratio base/new {med['base'] / med['new']:.2f}x" if args.base else ""
        print(f"{label:<36} {cells}{ratio}")
        print(f"{'':<36} heavy modules imported (new): {', '.join(heavy_imports(HERE, cmd)) or 'none'}")
        if args.base:
            print(f"{'':<36} heavy modules imported (base): {', '.join(heavy_imports(args.base, cmd)) or 'none'}")


if __name__ == "__main__":
    main()
