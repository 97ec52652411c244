"""Mutation benchmark of ``gainsynth verify`` (issue #16): >= 10,000 one-field mutations of the
genuine certificates (tests/data/certificates/), each sealed (digest recomputed) and verified by
the CLI's ``verify`` in a worker process (exit codes exactly as the console entry point maps them).

Run:  python benchmarks/mutation.py [--n 10000] [--seed 0] [--timeout 10] [--show 30] [--json FILE]

Reports: files, counts per outcome (exit 0 genuine-equivalent, exit 0 weaker, exit 1, exit 2, and the
failures: FALSE-ACCEPT = exit 0 with a tighter or different-gains claim, ACCEPT-MALFORMED = exit 0 on
ill-typed claims, EXIT-3, SLOW (> 5 s), TIMEOUT, BAD-EXIT), the slowest file with its mutation,
p50 / p99 seconds, and the first --show failures.  Exit status 1 when any failure occurred.
The engine and the acceptance rule are tests/mutation_engine.py (shared with tests/test_mutation.py).
"""
from __future__ import annotations

import argparse
import collections
import json
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

TREE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TREE / "tests"))
sys.path.insert(0, str(TREE))

import mutation_engine as E  # noqa: E402

ORDER = ("ok-0-equivalent", "ok-0-weaker", "ok-1", "ok-2", "FALSE-ACCEPT", "ACCEPT-MALFORMED", "EXIT-3", "SLOW",
         "TIMEOUT", "BAD-EXIT")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=2 * E.TIME_LIMIT, help="seconds before a run counts as hung")
    ap.add_argument("--show", type=int, default=30, help="failures to list")
    ap.add_argument("--json", type=Path, help="also write every failure and the summary here")
    a = ap.parse_args(argv)
    rnd = random.Random(a.seed)
    v = E.Verifier(timeout=a.timeout)
    counts: collections.Counter = collections.Counter()
    by_kind: dict = collections.defaultdict(collections.Counter)
    failures, times = [], []
    slowest = (0.0, "", "")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "mutated.json"
        for i in range(a.n):
            name = rnd.choice(E.GENUINE)
            gen = E.genuine(name)
            mut, desc = E.mutate(gen, rnd)
            E.write(mut, path)
            o = v.verify(path)
            verdict, why = E.judge(o, mut, gen)
            counts[verdict] += 1
            kind = desc.split(": ", 1)[1].split(" ")[0] if ": " in desc else desc.split(" ")[0]
            by_kind[verdict][kind] += 1
            times.append(o.seconds)
            if o.seconds > slowest[0]:
                slowest = (o.seconds, name, desc)
            if not verdict.startswith("ok"):
                failures.append({"i": i, "file": name, "mutation": desc, "outcome": verdict, "why": why,
                                 "exit": o.code, "seconds": round(o.seconds, 3)})
            if (i + 1) % 500 == 0:
                print(f"... {i + 1} files, {time.perf_counter() - t0:.0f} s, {len(failures)} failures", flush=True)
    v.close()
    times.sort()
    q = statistics.quantiles(times, n=100, method="inclusive") if len(times) >= 2 else times * 99
    print(f"\nfiles: {a.n} (seed {a.seed}, {len(E.GENUINE)} genuine certificates), "
          f"wall {time.perf_counter() - t0:.0f} s")
    labels = {"ok-0-equivalent": "exit 0, claims genuine-equivalent", "ok-0-weaker": "exit 0, claims weaker",
              "ok-1": "exit 1", "ok-2": "exit 2"}
    for k in ORDER:
        if counts[k] or k.startswith("ok"):
            top = ", ".join(f"{m} {c}" for m, c in by_kind[k].most_common(4)) if not k.startswith("ok") else ""
            print(f"  {labels.get(k, k):<36} {counts[k]:>6}  {top}")
    fa = counts["FALSE-ACCEPT"]
    print(f"FALSE ACCEPTS (exit 0 with a tighter or different-gains claim): {fa}")
    print(f"slowest: {slowest[0]:.2f} s  {slowest[1]}: {slowest[2]}")
    print(f"seconds per file: p50 {q[49]:.4f}, p99 {q[98]:.4f}, max {times[-1]:.2f}")
    if failures:
        print(f"\nfirst {min(a.show, len(failures))} of {len(failures)} failures:")
        for f in failures[:a.show]:
            print(f"  [{f['outcome']}] {f['file']}: {f['mutation']} -> exit {f['exit']}, {f['seconds']} s: "
                  f"{f['why'][:160]}")
    if a.json:
        a.json.write_text(json.dumps({"n": a.n, "seed": a.seed, "counts": dict(counts), "false_accepts": fa,
                                      "p50": q[49], "p99": q[98], "slowest": slowest, "failures": failures},
                                     indent=1))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
