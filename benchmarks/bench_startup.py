"""Fresh-process start-up: ``gainsynth --help`` and ``certify --no-sim`` (all methods), side by side.

    python benchmarks/bench_startup.py [--runs 7] [--base /tmp/gs-base] [--main /tmp/gs-main] [--cold]

Each run is a new interpreter (``python -c "from gainsynth.cli import main; main()" ...``) started
in the checkout under test, so the package imports from that checkout.  The trees are run
interleaved (base, main, new, base, ...) so machine load hits all alike; the table gives the
median and the ratios base / new, main / new (wall time; ``cpu`` is the median user + system
time of the process, less sensitive to load; numba and BLAS threads can make it exceed wall).
``--base`` is a checkout of main (e.g. ``git worktree add
/tmp/gs-base 95bb407``) and ``--main`` another one (today's main); without them only this tree
is timed.  The on-disk caches (compiled models, Proposition 1's proof, numba) live in
``$GAINSYNTH_CACHE_DIR``: by default every run shares it (warm after the first run); with
``--cold`` every run gets a new empty one, i.e. the first run after an install.  Python's
bytecode cache is allowed (``PYTHONDONTWRITEBYTECODE`` is dropped, as for an installed package,
whose ``.pyc`` files pip writes at install time); ``--no-bytecode`` keeps the caller's setting,
so that every module of a tree without ``__pycache__`` is compiled from source on every run.
Also lists, for each tree, the heavy modules each command imports (``cvxpy``, ``scs``, ``numba``, ``sympy``, ``scipy``).
"""
from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
COMMANDS = {
    "--help": ["--help"],
    "certify --no-sim": ["certify", "--k", "30", "1", "0.5", "0.001", "--no-sim"],
    "certify --no-sim (finite-time LMI)": ["certify", "--k", "30", "1", "3", "0.5", "--no-sim"],
}
HEAVY = ("cvxpy", "scs", "numba", "sympy", "scipy", "matplotlib", "dask")


BYTECODE = True


def _env(tree: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    if BYTECODE:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def run_once(tree: Path, args: list[str], cold: bool = False) -> tuple[float, float]:
    """(wall seconds, CPU seconds user + system) of one fresh process."""
    env = _env(tree)
    with tempfile.TemporaryDirectory(prefix="gs-cold-") as empty:
        if cold:
            env["GAINSYNTH_CACHE_DIR"] = empty
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "from gainsynth.cli import main; main()", *args], cwd=tree, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        wall = time.perf_counter() - t
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def heavy_imports(tree: Path, args: list[str]) -> list[str]:
    code = (f"import sys\nfrom gainsynth.cli import main\ntry:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)\n")
    env = _env(tree)
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
    return out.stderr.strip().splitlines()[-1].split() if out.stderr.strip() else []


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--base", type=Path, default=None, help="checkout of the original main to compare with")
    ap.add_argument("--main", type=Path, default=None, help="checkout of today's main to compare with")
    ap.add_argument("--cold", action="store_true", help="every run with a new, empty cache directory")
    ap.add_argument("--no-bytecode", action="store_true", help="keep PYTHONDONTWRITEBYTECODE as it is")
    args = ap.parse_args(argv)
    global BYTECODE
    BYTECODE = not args.no_bytecode
    trees = [(label, tree) for label, tree in (("base", args.base), ("main", args.main)) if tree]
    trees.append(("new", HERE))
    print("command:", " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    cache = "a new empty cache dir per run (cold)" if args.cold else \
        f"cache dir {os.environ.get('GAINSYNTH_CACHE_DIR', 'default')} (warm)"
    print(f"load average (1, 5, 15 min): {os.getloadavg()}; {args.runs} fresh processes per cell, interleaved; "
          f"{cache}; bytecode cache {'allowed' if BYTECODE else 'as the caller set it'}")
    for label, cmd in COMMANDS.items():
        for _, tree in trees:
            run_once(tree, cmd)                   # warm the OS file cache (and, unless --cold, the on-disk caches)
        times: dict = {t: [] for t, _ in trees}
        cpu: dict = {t: [] for t, _ in trees}
        for _ in range(args.runs):
            for t, tree in trees:
                wall, used = run_once(tree, cmd, args.cold)
                times[t].append(wall)
                cpu[t].append(used)
        med = {t: statistics.median(v) for t, v in times.items()}
        cells = "  ".join(f"{t} {med[t]:.3f} s (min {min(times[t]):.3f}, cpu {statistics.median(cpu[t]):.3f})"
                          for t, _ in trees)
        ratio = "".join(f"  {t}/new {med[t] / med['new']:.2f}x" for t, _ in trees if t != "new")
        print(f"{label:<36} {cells}{ratio}")
        for t, tree in trees:
            print(f"{'':<36} heavy modules imported ({t}): {', '.join(heavy_imports(tree, cmd)) or 'none'}")


if __name__ == "__main__":
    main()
