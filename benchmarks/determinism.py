"""Verdicts and bounds of two trees, side by side: does a refactor change any certificate?

Run once per tree (a worktree of the baseline, and this checkout), then compare:

    git worktree add --detach /tmp/gs-base <commit>
    python benchmarks/determinism.py run --tree /tmp/gs-base --out /tmp/base.json
    python benchmarks/determinism.py run --tree . --out /tmp/head.json
    python benchmarks/determinism.py compare /tmp/base.json /tmp/head.json

The gain sets: ``benchmarks/coverage.py``'s sample (``--n``, ``--seed``; default 500, seed 1) plus the
144-point bench grid of ``bench_sweep.py`` (k1 = 5:50:12 x k3 = 0.1:5:log12, k2 = 1, k4 = 0.001, the
paper's L).  Each is certified by the ellipsoid family of ``--tree`` (its sources first on sys.path);
verdict, form, ||S||, ||Z|| and the bound kind are written.  ``compare`` exits 1 on any difference.
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path


def run(tree: Path, out: Path, n: int, seed: int) -> None:
    sys.path.insert(0, str(tree / "benchmarks"))
    sys.path.insert(0, str(tree))
    import numpy as np
    from coverage import sample

    from gainsynth.families.ellipsoid import EllipsoidFamily
    from gainsynth.gains import DisturbanceBound, Gains

    grid = [(float(k1), 1.0, float(k3), 0.001, 0.35 * 3 ** 0.5)
            for k1, k3 in itertools.product(np.linspace(5, 50, 12), np.logspace(np.log10(0.1), np.log10(5), 12))]
    fam, rows, t0 = EllipsoidFamily(), [], time.perf_counter()
    for s in [tuple(x) for x in sample(n, seed)] + grid:
        r = fam.certify(Gains(*s[:4]), DisturbanceBound(L=s[4], L_dot=None))
        c = r.certificate
        rows.append({"k": list(s[:4]), "L": s[4], "verdict": r.verdict.value, "form": c.form if c else None,
                     "S": c.S_norm if c else None, "Z": c.Z_norm if c else None,
                     "kind": c.S_bound_kind if c else None})
    out.write_text(json.dumps(rows))
    print(f"{len(rows)} gain sets from {tree}, {time.perf_counter() - t0:.0f} s -> {out}")


def compare(a: Path, b: Path) -> int:
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    if len(ra) != len(rb):
        print(f"different samples: {len(ra)} vs {len(rb)} gain sets")
        return 1
    keys = ("verdict", "form", "S", "Z", "kind")
    diff = [(x, y) for x, y in zip(ra, rb) if [x[k] for k in keys] != [y[k] for k in keys]]
    cert = sum(r["verdict"] == "certified" for r in rb)
    print(f"{len(rb)} gain sets; certified {sum(r['verdict'] == 'certified' for r in ra)} -> {cert}; "
          f"differences in verdict, form, ||S||, ||Z|| or kind: {len(diff)}")
    for x, y in diff[:20]:
        print(" ", x, "\n ->", y)
    return 1 if diff else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1])
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--n", type=int, default=500)
    r.add_argument("--seed", type=int, default=1)
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        run(args.tree.resolve(), args.out, args.n, args.seed)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
