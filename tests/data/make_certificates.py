"""Regenerate the genuine certificate fixtures of tests/data/certificates/ (the forgery battery's
starting points: every ellipsoid form, finite-time certified, prop1 infeasible).

    PYTHONPATH=. python tests/data/make_certificates.py [--only NAME ...] [--no-curve]

(about 50 s, most of it the opt-in gsta-curve form: 45 s measured on 2026-12-18).

Each entry: file name -> (gains, L, L_dot, methods, options, expected ellipsoid form or None).
The script refuses to write a file whose evidence is not the expected form / verdict, so a
fixture cannot silently change meaning when the search changes.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gainsynth
from gainsynth.certfile import save_certificate, verify_certificate

HERE = Path(__file__).resolve().parent / "certificates"
PAPER_L = 0.35 * 3 ** 0.5

#: name -> (gains, L, L_dot, methods, options, expected: {method: (verdict, ellipsoid form or None)})
CASES = {
    "paper-3state": ((30, 1, 0.5, 0.001), None, None, ["ellipsoid", "prop1"],
                     {"ellipsoid": {"forms": ["3-state"]}},
                     {"ellipsoid": ("certified", "3-state"), "prop1": ("infeasible", None)}),
    "paper-energy": ((30, 1, 0.5, 0.001), None, None, ["ellipsoid"], {"ellipsoid": {"forms": ["energy"]}},
                     {"ellipsoid": ("certified", "energy")}),
    "classical-2state": ((30, 0, 0.5, 0), None, None, ["ellipsoid"], {},
                         {"ellipsoid": ("certified", "2-state")}),
    "gsta-10-2-5-0": ((10, 2, 5, 0), 1.0, None, ["ellipsoid"], {"ellipsoid": {"forms": ["gsta"]}},
                      {"ellipsoid": ("certified", "gsta")}),
    "region-10-2-5-0": ((10, 2, 5, 0), 1.0, None, ["ellipsoid"], {},
                        {"ellipsoid": ("certified", "region")}),
    "region-energy-outer": ((2.294285515640151, 1.1695891652657415, 6.8628907355146245, 0.0),
                            1.0865210286376323, None, ["ellipsoid"], {},
                            {"ellipsoid": ("certified", "region")}),
    "finite-time-30-1-5": ((30, 1, 5, 0.001), None, None, ["finite-time", "ellipsoid"], {},
                           {"finite-time": ("certified", None), "ellipsoid": ("certified", None)}),
}
#: the opt-in curve variant of the gsta form (its evidence says form "gsta", variant "curve")
CURVE = {"gsta-curve": ((1.547, 4.468, 0.05714, 0.0), 1.062, None, ["ellipsoid"],
                        {"ellipsoid": {"forms": ["gsta-curve"]}}, {"ellipsoid": ("certified", None)})}


def make(name, case) -> dict:
    k, L, L_dot, methods, options, expected = case
    t = time.perf_counter()
    report = gainsynth.certify(k, L=L, L_dot=L_dot, methods=methods, sim=False, options=options,
                               require=methods[0])
    dt = time.perf_counter() - t
    for m, (verdict, form) in expected.items():
        res = report.results[m]
        got_form = (res.evidence or {}).get("form")
        if res.verdict.value != verdict or (form is not None and got_form != form):
            raise SystemExit(f"{name}: {m} gave {res.verdict.value} form {got_form}, expected {verdict} {form}"
                             f" ({res.reason})")
    path = HERE / f"{name}.json"
    save_certificate(report, path)
    chk = verify_certificate(path)
    if not chk.passed:
        raise SystemExit(f"{name}: the written file does not verify: {chk.problems}")
    forms = {m: (r.evidence or {}).get("form") for m, r in report.results.items()}
    print(f"{name}: {dt:.1f} s, verdicts {[r.verdict.value for r in report.results.values()]}, forms {forms}, "
          f"{path.stat().st_size} bytes", flush=True)
    return json.loads(path.read_text())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--no-curve", action="store_true", help="skip the opt-in gsta-curve form (45 s)")
    a = ap.parse_args(argv)
    HERE.mkdir(parents=True, exist_ok=True)
    cases = dict(CASES, **({} if a.no_curve else CURVE))
    for name, case in cases.items():
        if a.only and name not in a.only:
            continue
        make(name, case)


if __name__ == "__main__":
    sys.exit(main())
