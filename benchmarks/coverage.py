"""Coverage and tightness of the ellipsoid family over the audit box.

Run (from the checkout root):

    python benchmarks/coverage.py --n 500 --seed 1 [--attack-every 10] [--budget 20]

Samples ``n`` gain sets (seeded) from the audit box: log-uniform k1 in [1, 100], k3 in
[0.05, 20]; k2 in {0} (prob. 1/4) or log-uniform [0.01, 10]; k4 in {0} (1/4) or log-uniform
[1e-4, 5]; L uniform [0.05, 3].  For every set: the ellipsoid verdict, form, bounds, time.
Printed: coverage (certified share, per form), every unknown with its reason, and the tightness
quantiles of the ||S|| and ||Z|| bounds over the strongest attack:

* for every certified set, the *flip* attack (an admissible scalar trajectory: the equilibrium
  (S, Z) = (0, L e) of xi = -L e, then xi = +L e; integrated with RK4, step halved until the
  peak changes by < 1e-4 relative) and the proven floors (``gainsynth.floors``);
* for every ``attack-every``-th certified set also ``simulation.crosscheck.cross_check(...,
  quick=False)`` (disturbance library, relays, tuned adversary search); a violation there is a
  contradicted certificate and is listed.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np

from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.floors import proven_floor_S, proven_floor_Z
from gainsynth.gains import Disturbance, Gains


def sample(n: int, seed: int) -> list:
    """``n`` (k1, k2, k3, k4, L) from the audit box (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k1 = 10 ** rng.uniform(0, 2)
        k3 = 10 ** rng.uniform(math.log10(0.05), math.log10(20))
        k2 = 0.0 if rng.random() < 0.25 else 10 ** rng.uniform(-2, 1)
        k4 = 0.0 if rng.random() < 0.25 else 10 ** rng.uniform(-4, math.log10(5))
        L = rng.uniform(0.05, 3)
        out.append((float(k1), float(k2), float(k3), float(k4), float(L)))
    return out


def _flip_peak(k, L, dt):
    """Peak of s after xi flips from -L to +L at the equilibrium (s, z) = (0, L) (RK4)."""
    k1, k2, k3, k4 = k

    def f(s, z):
        sg = 1.0 if s > 0 else (-1.0 if s < 0 else 1.0)
        return (-k1 * math.copysign(math.sqrt(abs(s)), s) - k2 * s + z + L, -k3 * sg - k4 * s)
    s, z, best = 0.0, L, 0.0
    t = 0.0
    while t < 4 * L / k3 + dt:
        a = f(s, z)
        b = f(s + dt / 2 * a[0], z + dt / 2 * a[1])
        c = f(s + dt / 2 * b[0], z + dt / 2 * b[1])
        d = f(s + dt * c[0], z + dt * c[1])
        s += dt / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
        z += dt / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
        t += dt
        best = max(best, s)
        if z < 0 and s < best * 0.5:       # past the peak: s only falls from here
            break
    return best


def flip_attack(k, L) -> float:
    """The flip attack's peak ||S||, with the step halved until it settles (1e-4 relative)."""
    k1 = k[0]
    dt = min(L / k1 ** 2, L / k[2]) / 50
    prev = _flip_peak(k, L, dt)
    for _ in range(6):
        dt /= 2
        cur = _flip_peak(k, L, dt)
        if abs(cur - prev) <= 1e-4 * max(cur, 1e-300):
            return cur
        prev = cur
    return cur


def q(xs, p):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    i = min(len(xs) - 1, max(0, int(math.ceil(p * len(xs))) - 1))
    return xs[i]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--attack-every", type=int, default=0,
                    help="also cross_check(quick=False) every N-th certified set (0: never)")
    ap.add_argument("--budget", type=int, default=20, help="adversary-search budget of the cross-check")
    ap.add_argument("--no-flip", action="store_true", help="skip the flip attack")
    a = ap.parse_args(argv)
    print("command: python benchmarks/coverage.py " + " ".join(sys.argv[1:] if argv is None else argv))
    fam = EllipsoidFamily()
    rows = []
    t_all = time.perf_counter()
    n_cert = 0
    for i, (k1, k2, k3, k4, L) in enumerate(sample(a.n, a.seed)):
        g = Gains(k1, k2, k3, k4)
        t0 = time.perf_counter()
        r = fam.certify(g, Disturbance(L=L, L_dot=None))
        dt = time.perf_counter() - t0
        row = {"i": i, "k": (k1, k2, k3, k4), "L": L, "verdict": str(r.verdict), "sec": dt,
               "form": r.evidence.get("form"), "reason": r.reason}
        if r.certified:
            n_cert += 1
            b = r.evidence["bounds"]
            row.update(S=b["S_norm"], Z=b["Z_norm"])
            fS = proven_floor_S(L, k1, k2, k3, k4)
            row["S_floor"] = fS
            row["Z_floor"] = proven_floor_Z(L)
            row["S_att"] = max(flip_attack((k1, k2, k3, k4), L) if not a.no_flip else 0.0, fS or 0.0)
            row["Z_att"] = L               # the equilibrium (0, L e) of xi = -L e
            if a.attack_every and (n_cert - 1) % a.attack_every == 0:
                from gainsynth.simulation.crosscheck import CertifiedBounds, cross_check
                cc = cross_check(g, CertifiedBounds(**r.certificate.bounds_for_crosscheck()), quick=False,
                                 search_budget=a.budget)
                w = cc.to_json()["worst"]
                row["cc"] = {"S": w.get("S_norm"), "Z": w.get("Z_norm"), "violations": len(cc.violations),
                             "first": str(cc.violations[0]) if cc.violations else ""}
                row["S_att"] = max(row["S_att"], w.get("S_norm") or 0.0)
                row["Z_att"] = max(row["Z_att"], w.get("Z_norm") or 0.0)
        rows.append(row)
        print(f"{i:4d} k=({k1:.4g}, {k2:.4g}, {k3:.4g}, {k4:.4g}) L={L:.3f} {row['verdict']:9s} "
              f"{row.get('form') or '':14s} {dt:6.2f}s"
              + (f" S/att={row['S'] / row['S_att']:.3f} Z/att={row['Z'] / row['Z_att']:.3f}" if r.certified else ""),
              flush=True)
    report(rows, time.perf_counter() - t_all)


def report(rows, total) -> None:
    n = len(rows)
    cert = [r for r in rows if r["verdict"] == "certified"]
    print(f"\n== coverage: {len(cert)}/{n} certified ({100 * len(cert) / n:.1f} %)")
    forms: dict = {}
    for r in cert:
        forms[r["form"]] = forms.get(r["form"], 0) + 1
    for f, c in sorted(forms.items(), key=lambda x: -x[1]):
        print(f"   {f:16s} {c:4d} ({100 * c / n:.1f} %)")
    unk = [r for r in rows if r["verdict"] != "certified"]
    print(f"== unknown: {len(unk)}")
    for r in unk:
        k = r["k"]
        print(f"   #{r['i']} k=({k[0]:.6g}, {k[1]:.6g}, {k[2]:.6g}, {k[3]:.6g}) L={r['L']:.6g}: {r['reason']}")
    cc = [r for r in cert if "cc" in r]
    bad = [r for r in cc if r["cc"]["violations"]]
    print(f"== cross-checked (quick=False): {len(cc)}; contradicted: {len(bad)}")
    for r in bad:
        print(f"   #{r['i']} {r['k']} L={r['L']}: {r['cc']['first']}")
    for key in ("S", "Z"):
        rat = [r[key] / r[f"{key}_att"] for r in cert]
        print(f"== ||{key}|| bound / attack: median {statistics.median(rat):.3f}  p95 {q(rat, 0.95):.3f}  "
              f"max {max(rat):.3f}" if rat else f"== ||{key}||: nothing certified")
        fl = [r[key] / r[f"{key}_floor"] for r in cert if r.get(f"{key}_floor")]
        if fl:
            print(f"   ||{key}|| bound / proven floor: median {statistics.median(fl):.3f}  p95 {q(fl, 0.95):.3f}  "
                  f"max {max(fl):.3f}")
    for f in sorted(forms):
        rat = [r["S"] / r["S_att"] for r in cert if r["form"] == f]
        print(f"   {f:16s} ||S||/attack median {statistics.median(rat):.3f} max {max(rat):.3f}")
    ts = [r["sec"] for r in rows]
    print(f"== certify time per set: median {statistics.median(ts):.3f} s  p95 {q(ts, 0.95):.3f} s  "
          f"max {max(ts):.3f} s  total {sum(ts):.1f} s (wall incl. attacks {total:.1f} s)")


if __name__ == "__main__":
    main()
