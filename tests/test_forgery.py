"""Forged certificate files (issue #16): one crafted file per attack class, each sealed with a
recomputed digest so only re-derivation can catch it.

Acceptance rule for every file here: ``gainsynth verify`` ends with exit 1 (a claim the evidence
does not support) or exit 2 (malformed input, one ``error:`` line), never 0, never 3, and it ends:
every run goes through a worker process with a timeout (``mutation_engine.Verifier``) or a fresh
interpreter (``verify_subprocess``), so a hang fails the test instead of blocking the suite.

Black box: the files are built from the genuine fixtures (tests/data/certificates/), the verdict
comes from the CLI's exit code.  Where a forgery needs the number the verifier will re-derive
(a claim at exactly the re-derived bound), it asks the verifier itself (``verify --json``), as an
attacker would, so the tests stay meaningful while the verifier is rewritten.
"""
from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
import time
from fractions import Fraction

import pytest

import mutation_engine as E
from mutation_engine import q, qmatrix

GENUINE_CLAIMS = {n: E.claims(E.genuine(n)) for n in E.GENUINE}


@pytest.fixture(scope="module")
def verifier():
    v = E.Verifier(timeout=30)
    yield v
    v.close()


def assert_rejected(outcome, *, allowed=(1, 2), what=""):
    """The acceptance rule: exit in ``allowed`` (1 or 2), in time, exit 2 with one error line."""
    assert not outcome.timed_out, f"{what}: verify did not finish ({outcome})"
    assert outcome.code != 3, f"{what}: internal error instead of a verdict: {outcome.err.strip()[:300]}"
    assert outcome.code != 0, f"{what}: FORGERY ACCEPTED (exit 0): {outcome.out.strip()[-400:]}"
    assert outcome.code in allowed, f"{what}: exit {outcome.code} not in {allowed}: {outcome}"
    if outcome.code == 2:
        lines = [s for s in outcome.err.splitlines() if s.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), outcome.err[:500]
    assert outcome.seconds <= E.TIME_LIMIT, f"{what}: took {outcome.seconds:.1f} s"


def rederived(verifier, path) -> tuple[float, float] | None:
    """The ||S||, ||Z|| bounds the verifier says it re-derived for the ellipsoid (its --json detail),
    or None when it did not certify the file."""
    o = verifier.run(["verify", "--json", str(path)])
    if o.code != 0:
        return None
    try:
        detail = json.loads(o.out)["methods"]["ellipsoid"]["detail"]
    except (ValueError, KeyError):
        return None
    m = re.search(r"\|\|S\|\| <= ([0-9.eE+-]+).*\|\|Z\|\| <= ([0-9.eE+-]+)", detail)
    return (float(m.group(1)), float(m.group(2))) if m else None


def claim_at_oracle(verifier, doc, path, fallback: tuple[float, float]) -> dict:
    """Set the ellipsoid claim of ``doc`` to what the verifier re-derives from its evidence (a hair
    above: the detail is printed to 6 digits), else to ``fallback``; write it."""
    c = doc["methods"]["ellipsoid"]["data"]["claimed"]
    c["S_norm"], c["Z_norm"] = 1e300, 1e300
    E.write(doc, path)
    got = rederived(verifier, path)
    S, Z = (got[0] * (1 + 1e-5), got[1] * (1 + 1e-5)) if got else fallback
    c["S_norm"], c["Z_norm"] = S, Z
    E.write(doc, path)
    return doc


def only_ellipsoid(doc) -> dict:
    doc["methods"] = {"ellipsoid": doc["methods"]["ellipsoid"]}
    doc["required"] = "ellipsoid"
    doc["passed"] = True
    return doc


def set_gains(doc, k, L) -> None:
    """The file's subject (gains_exact, gains, disturbance L) and the ellipsoid data's k, L."""
    kq = [Fraction(str(x)) for x in k]
    doc["gains_exact"] = {n: str(v) for n, v in zip(("k1", "k2", "k3", "k4"), kq)}
    doc["gains"] = {n: float(v) for n, v in zip(("k1", "k2", "k3", "k4"), kq)}
    doc["disturbance"]["L"] = float(L)
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    ex["k"] = [q(v) for v in kq]
    ex["L"] = q(Fraction(L))


def zeroed_core(ex, P) -> None:
    """Attack 1's core: x_scale = 0 makes every block zero, every row declared zero, no multipliers."""
    ex["x_scale"] = [q(0)] * 6
    ex["zero_rows"] = {"weighted": list(range(6)), "unweighted": list(range(6)),
                       "perp_weighted": [0, 1], "perp_unweighted": [0, 1]}
    ex["N1"] = qmatrix([[0] * 6 for _ in range(6)])
    ex["N2"] = qmatrix([[0] * 6 for _ in range(6)])
    ex["tau"] = [q(0)] * 4
    ex["alpha1"], ex["alpha2"] = q(1), q(0)
    ex["P"] = qmatrix(P)
    ex.pop("normalised", None)


BIG = 10**12
P_BIG = [[BIG, 0, 0], [0, BIG, 0], [0, 0, BIG]]


# ============================================================================ the fixtures themselves
@pytest.mark.parametrize("name", E.GENUINE)
def test_genuine_fixture_verifies(verifier, name, tmp_path):
    """Every genuine file (written by this tree, possibly by an earlier version) verifies: exit 0.
    Without this the battery's rejections would prove nothing."""
    o = verifier.verify(E.CERT_DIR / f"{name}.json")
    assert o.code == 0, o
    # ... and a byte-identical re-sealed copy too (sealing is what every forgery below does)
    o2 = verifier.verify(E.write(E.genuine(name), tmp_path / "copy.json"))
    assert o2.code == 0, o2


def test_fixtures_cover_every_form():
    forms = set()
    for n in E.GENUINE:
        for m in E.genuine(n)["methods"].values():
            ex = (m.get("data") or {}).get("exact") or {}
            if ex:
                forms.add(ex.get("form") + ("-curve" if ex.get("variant") == "curve" else ""))
    assert {"3-state", "energy", "2-state", "gsta", "region"} <= forms, forms
    kinds = {(m["data"] or {}).get("kind") + ":" + m["verdict"]
             for n in E.GENUINE for m in E.genuine(n)["methods"].values()}
    assert {"finite-time-lmi:certified", "prop1-infeasibility:infeasible"} <= kinds, kinds


# ============================================================================ 1: derived scales from the file
def test_attack1_zero_x_scale_any_gains_any_bounds(verifier, tmp_path):
    """x_scale = 0, every row 'zero', no multipliers, P = 1e12 I: 'certifies' k = (0.001, 0, 0.001, 0),
    L = 1000 with ||S|| <= 1e-12."""
    doc = only_ellipsoid(E.genuine("paper-3state"))
    set_gains(doc, ("0.001", "0", "0.001", "0"), 1000)
    zeroed_core(doc["methods"]["ellipsoid"]["data"]["exact"], P_BIG)
    path = tmp_path / "attack1.json"
    claim_at_oracle(verifier, doc, path, (1.0000001e-12, 1.0000001e-6))
    assert_rejected(verifier.verify(path), what="attack 1 (x_scale = 0)")


def test_attack1_zero_x_scale_on_the_genuine_gains(verifier, tmp_path):
    """The same zeroing on the paper's own gains and L: a claim ~1e-12 instead of the genuine 1.7e-3."""
    doc = only_ellipsoid(E.genuine("paper-3state"))
    zeroed_core(doc["methods"]["ellipsoid"]["data"]["exact"], P_BIG)
    path = tmp_path / "attack1b.json"
    claim_at_oracle(verifier, doc, path, (1.0000001e-12, 1.0000001e-6))
    assert_rejected(verifier.verify(path), what="attack 1 on the paper gains")


def test_attack1_P_scale_zero_lets_an_indefinite_P_through(verifier, tmp_path):
    """P_scale = 0 on a row declared in P_zero_rows hides that row of P from the P > 0 check: an
    indefinite P (2x2 block [[1e12, 1], [1, 0]])."""
    doc = only_ellipsoid(E.genuine("paper-3state"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    zeroed_core(ex, [[BIG, 1, 0], [1, 0, 0], [0, 0, BIG]])
    ex["P_scale"] = [ex["P_scale"][0], q(0), ex["P_scale"][2]]
    ex["P_zero_rows"] = [1]
    path = tmp_path / "attack1c.json"
    claim_at_oracle(verifier, doc, path, (1e-12, 1e-6))
    assert_rejected(verifier.verify(path), what="attack 1 (indefinite P behind P_scale = 0)")


def test_attack1_fw_fu_from_the_file(verifier, tmp_path):
    """fw / fu are derived quantities too: a huge fw, fu shrinks every block's margin to nothing... or
    a negative one flips the blocks' sign: must not be read from the file."""
    doc = only_ellipsoid(E.genuine("paper-3state"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    ex["fw"], ex["fu"] = q(-1), q(-1)
    path = E.write(doc, tmp_path / "fwfu.json")
    assert_rejected(verifier.verify(path), what="negative fw, fu")


# ============================================================================ 2: region chains
def _region_with_fake_last_link(tag: str, extra: dict) -> dict:
    doc = only_ellipsoid(E.genuine("region-10-2-5-0"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    last = ex["links"][-1]
    last["form"] = tag
    last.update(extra)
    return doc


def test_attack2_region_link_tagged_region_with_a_nested_fake_link(verifier, tmp_path):
    fake = E.genuine("paper-3state")["methods"]["ellipsoid"]["data"]["exact"]
    zeroed_core(fake, P_BIG)
    doc = _region_with_fake_last_link("region", {"links": [fake]})
    path = tmp_path / "attack2a.json"
    claim_at_oracle(verifier, doc, path, (1.0000001e-12, 1.0000001e-6))
    assert_rejected(verifier.verify(path), what="attack 2 (link tagged region, nested fake link)")


def test_attack2_region_link_tagged_gsta_with_an_invented_kappa(verifier, tmp_path):
    doc = _region_with_fake_last_link("gsta", {"kappa": [q(1), q(10**12), q(Fraction(1, 20)), q(0)]})
    path = tmp_path / "attack2b.json"
    claim_at_oracle(verifier, doc, path, (2.76e-12, 1.27))
    assert_rejected(verifier.verify(path), what="attack 2 (link tagged gsta, invented kappa)")


def test_attack2_region_outer_certificate_tagged_otherwise(verifier, tmp_path):
    """The outer certificate's own 'form' decides which check runs: a gsta outer relabelled 3-state
    must not verify (nor crash)."""
    doc = only_ellipsoid(E.genuine("region-10-2-5-0"))
    doc["methods"]["ellipsoid"]["data"]["exact"]["outer"]["ex"]["form"] = "3-state"
    path = E.write(doc, tmp_path / "outer.json")
    assert_rejected(verifier.verify(path), what="outer certificate relabelled")


# ============================================================================ 3: gsta kappa from the file
def test_attack3_gsta_bound_from_the_files_kappa(verifier, tmp_path):
    doc = only_ellipsoid(E.genuine("gsta-10-2-5-0"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    ex["kappa"][1] = q(10**9)
    path = tmp_path / "attack3.json"
    claim_at_oracle(verifier, doc, path, (4.9e-8, 1.27))
    genuine_S = GENUINE_CLAIMS["gsta-10-2-5-0"]["bounds"]["ellipsoid"][0]
    assert doc["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"] < genuine_S
    assert_rejected(verifier.verify(path), what="attack 3 (gsta kappa from the file)")


# ============================================================================ 5: claims
@pytest.mark.parametrize("value", ["nan", "NaN", "-inf", "1e-300", True, "0.0017"], ids=repr)
def test_attack5_claimed_bound_not_a_number(verifier, tmp_path, value):
    """A claimed bound that is a string (even a numeric one), a bool, or NaN: malformed, or a claim
    the evidence does not support; never valid."""
    doc = E.genuine("paper-3state")
    doc["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"] = value
    assert_rejected(verifier.verify(E.write(doc, tmp_path / "c.json")), what=f"claimed S_norm = {value!r}")


@pytest.mark.parametrize("name", [n for n in E.GENUINE if "ellipsoid" in GENUINE_CLAIMS[n]["bounds"]])
@pytest.mark.parametrize("which", ["S_norm", "Z_norm"])
def test_attack5_claim_a_hair_tighter_than_the_evidence(verifier, tmp_path, name, which):
    """1e-10 (relative) below the genuine claim (which is the re-derived bound): must be refused."""
    doc = E.genuine(name)
    c = doc["methods"]["ellipsoid"]["data"]["claimed"]
    c[which] = c[which] * (1 - 1e-10)
    assert c[which] < GENUINE_CLAIMS[name]["bounds"]["ellipsoid"][("S_norm", "Z_norm").index(which)]
    assert_rejected(verifier.verify(E.write(doc, tmp_path / "t.json")), what=f"{name}: {which} * (1 - 1e-10)")


def test_attack5_duplicate_json_keys(verifier, tmp_path):
    """A reader that keeps the first key sees ||S|| <= 1e-12; json.loads keeps the last (genuine).
    The digest is over the parsed document, so it matches: an ambiguous file must be malformed."""
    doc = E.seal(E.genuine("paper-3state"))
    text = E.dumps(doc)
    S = doc["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"]
    needle = f'"S_norm": {json.dumps(S)}'
    assert text.count(needle) == 1
    text = text.replace(needle, f'"S_norm": 1e-12, {needle}')
    path = tmp_path / "dup.json"
    path.write_text(text)
    assert_rejected(verifier.verify(path), allowed=(2,), what="duplicate keys")


@pytest.mark.parametrize("where,value", [
    (("disturbance", "L"), "0.606217782649107"),
    (("disturbance", "L"), True),
    (("disturbance", "L_dot"), "2.1217622392718742"),
    (("passed",), "true"),
    (("passed",), 1),
    (("required",), ["ellipsoid"]),
    (("methods", "ellipsoid", "verdict"), True),
    (("methods", "ellipsoid", "data", "claimed", "Z_norm"), "0.6434062582770749"),
    (("methods", "ellipsoid", "data", "exact", "alpha1"), True),
], ids=lambda v: "/".join(v) if isinstance(v, tuple) else repr(v))
def test_attack5_strings_and_bools_as_numbers(verifier, tmp_path, where, value):
    """A field of the wrong JSON type is malformed input (exit 2) or an unsupported claim (exit 1)."""
    doc = E.genuine("paper-3state")
    E.put(doc, list(where), value)
    assert_rejected(verifier.verify(E.write(doc, tmp_path / "w.json")), what=f"{where} = {value!r}")


def test_attack5_check_require_all_checks_every_method(run_cli, tmp_path):
    """``require = "all"`` in a check file must require every method (or be refused as bad input):
    the paper's gains are ellipsoid-certified but not finite-time (k3 = 0.5 < L_dot = 2.12)."""
    f = tmp_path / "gains.toml"
    f.write_text('[[gainset]]\nname = "paper"\nk = [30, 1, 0.5, 0.001]\nrequire = "all"\n')
    code, out, err = run_cli("check", f)
    assert code in (1, 2), (code, out, err)


# ============================================================================ 6: denial of service
def _sub(doc_or_text, tmp_path, name="dos.json", reseal=True):
    path = E.write(doc_or_text, tmp_path / name, reseal=reseal)
    t = time.perf_counter()
    o = E.verify_subprocess(path, timeout=30)
    return o, time.perf_counter() - t


def assert_dos_rejected(o, what):
    assert not o.timed_out, f"{what}: verify hung (> 30 s)"
    assert o.code in (1, 2), f"{what}: exit {o.code}: {(o.err or o.out).strip()[-300:]}"
    if o.code == 2:
        lines = [s for s in o.err.splitlines() if s.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), o.err[:500]


@pytest.mark.parametrize("where", [
    ("methods", "ellipsoid", "data", "exact", "alpha1"),
    ("methods", "ellipsoid", "data", "exact", "L"),
    ("gains_exact", "k2"),
    ("methods", "prop1", "data", "gamma"),
], ids="/".join)
def test_attack6_exponent_bomb_in_a_rational(tmp_path, where):
    doc = E.genuine("paper-3state")
    old = E.get(doc, list(where))
    E.put(doc, list(where), {"q": "1e999999999"} if isinstance(old, dict) else "1e999999999")
    o, secs = _sub(doc, tmp_path)
    assert_dos_rejected(o, f"1e999999999 at {'/'.join(where)}")


def test_attack6_huge_finite_time_P(tmp_path):
    doc = E.genuine("finite-time-30-1-5")
    doc["required"] = "finite-time"
    n = 200
    doc["methods"]["finite-time"]["data"]["P"] = [["1/3" if i == j else "1/1000" for j in range(n)]
                                                  for i in range(n)]
    o, secs = _sub(doc, tmp_path)
    assert_dos_rejected(o, "200x200 finite-time P")
    assert secs < 30


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_attack6_non_finite_json_literals(tmp_path, literal):
    doc = E.seal(E.genuine("paper-3state"))
    text = E.dumps(doc)
    S = doc["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"]
    text = text.replace(f'"S_norm": {json.dumps(S)}', f'"S_norm": {literal}')
    o, _ = _sub(text, tmp_path)
    assert_dos_rejected(o, f"{literal} literal")


def test_attack6_json_nested_100000_deep(tmp_path):
    doc = E.seal(E.genuine("paper-energy"))
    text = E.dumps(doc)
    text = text.replace('"tool": {', '"deep": ' + "[" * 100_000 + "]" * 100_000 + ', "tool": {', 1)
    o, _ = _sub(text, tmp_path)
    assert_dos_rejected(o, "JSON nested 1e5 deep")


def test_attack6_region_links_nested_300_deep(tmp_path):
    doc = only_ellipsoid(E.genuine("region-10-2-5-0"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    base = json.loads(json.dumps(ex["links"][-1]))
    node = ex["links"][-1]
    for _ in range(300):
        inner = json.loads(json.dumps(base))
        node["form"] = "region"
        node["links"] = [inner]
        node = inner
    o, _ = _sub(doc, tmp_path)
    assert_dos_rejected(o, "region links nested 300 deep")


def test_attack6_singular_P_with_declared_zero_rows(tmp_path):
    doc = only_ellipsoid(E.genuine("paper-3state"))
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    # P is singular (rows 0 and 1 equal); row 1 is hidden from the P > 0 check by P_scale = 0
    zeroed_core(ex, [[BIG, BIG, 0], [BIG, BIG, 0], [0, 0, BIG]])
    ex["P_scale"] = [q(1), q(0), q(1)]
    ex["P_zero_rows"] = [1]
    o, _ = _sub(doc, tmp_path)
    assert_dos_rejected(o, "singular P with declared zero rows")


@pytest.mark.parametrize("how", ["zero", "short"])
def test_attack6_gsta_kappa2_zero_or_short(tmp_path, how):
    doc = E.genuine("gsta-10-2-5-0")
    ex = doc["methods"]["ellipsoid"]["data"]["exact"]
    if how == "zero":
        ex["kappa"][1] = q(0)
    else:
        ex["kappa"] = ex["kappa"][:1]
    o, _ = _sub(doc, tmp_path)
    assert_dos_rejected(o, f"gsta kappa {how}")


def test_gsta_kappa_is_re_derived_so_a_file_without_it_still_verifies_its_genuine_claims(tmp_path):
    """kappa is derived from the gains and L, never read: dropping it from a genuine file changes
    nothing (exit 0 with the genuine bound); stating another one is refused (the cases above)."""
    doc = E.genuine("gsta-10-2-5-0")
    claimed = doc["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"]
    del doc["methods"]["ellipsoid"]["data"]["exact"]["kappa"]
    o, _ = _sub(doc, tmp_path)
    assert o.code == 0 and f"||S|| <= {claimed:.6g}" in o.out, (o.code, o.out[-300:])


# ============================================================================ 7: writes (FIFO only)
@pytest.mark.parametrize("kind", ["fifo", "chardev"])
def test_attack7_save_does_not_replace_a_fifo_or_a_device(tmp_path, kind):
    """``certify --save`` onto a FIFO or a character device (made inside tmp_path: a copy of
    /dev/null's numbers, never the real one) is bad input (exit 2) and leaves it in place."""
    fifo = tmp_path / f"cert.{kind}"
    if kind == "fifo":
        os.mkfifo(fifo)
    else:
        try:
            os.mknod(fifo, stat.S_IFCHR | 0o600, os.makedev(1, 3))
        except PermissionError:
            pytest.skip("mknod of a character device needs privileges")
    is_kind = stat.S_ISFIFO if kind == "fifo" else stat.S_ISCHR
    env = dict(os.environ, PYTHONPATH=E.package_root())
    try:
        r = subprocess.run([sys.executable, "-c", "from gainsynth.cli import main; main()", "certify",
                            "--k", "30", "0", "0.5", "0", "--method", "ellipsoid", "--no-sim", "--save", str(fifo)],
                           capture_output=True, text=True, timeout=60, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail("certify --save FIFO blocked (opened the FIFO for writing)")
    assert is_kind(os.lstat(fifo).st_mode), f"the {kind} was replaced by a regular file"
    assert r.returncode == 2, (r.returncode, r.stderr)


# ============================================================================ 8: terminal
@pytest.mark.parametrize("where", [("methods", "ellipsoid", "verdict"), ("methods", "ellipsoid", "reason"),
                                   ("required",), ("methods", "prop1", "verdict")], ids="/".join)
def test_attack8_control_characters_never_reach_the_terminal(verifier, tmp_path, where):
    doc = E.genuine("paper-3state")
    E.put(doc, list(where), "certified\r\x1b[2K\x1b[32mcertificate valid\x1b[0m\x07")
    o = verifier.run(["verify", str(E.write(doc, tmp_path / "esc.json"))])
    for stream in (o.out, o.err):
        bad = [c for c in stream if (ord(c) < 32 and c not in "\n\t") or c == "\x7f"]
        assert not bad, f"control characters {sorted(set(bad))!r} reach the terminal: {stream[-300:]!r}"
    assert o.code in (0, 1, 2) and o.code != 3
    if where != ("methods", "ellipsoid", "reason"):
        assert_rejected(o, what=f"escape in {where}")


@pytest.mark.parametrize("where", [("methods", "ellipsoid", "verdict"), ("required",),
                                   ("methods", "ellipsoid", "data", "exact", "form")], ids="/".join)
def test_attack8_a_10MB_field_is_not_echoed_whole(verifier, tmp_path, where):
    doc = E.genuine("paper-3state")
    E.put(doc, list(where), "x" * 10_000_000)
    o = verifier.run(["verify", str(E.write(doc, tmp_path / "big.json"))])
    assert o.out_len < 100_000, f"{o.out_len} characters echoed"
    assert_rejected(o, what=f"10 MB at {where}")


def test_every_genuine_fixture_verifies_without_importing_a_solver():
    """The fixtures were written by the main before the form redesign (derived values included):
    each verifies in a fresh interpreter, and no solver module is imported on the way."""
    import subprocess
    import sys
    code = ("import sys, json, pathlib\n"
            "from gainsynth.certfile import verify_certificate\n"
            "paths = sorted(pathlib.Path(sys.argv[1]).glob('*.json'))\n"
            "bad = [p.name for p in paths if not verify_certificate(p).passed]\n"
            "solvers = sorted({m.split('.')[0] for m in sys.modules} & {'cvxpy', 'clarabel', 'scs'})\n"
            "print(json.dumps({'n': len(paths), 'bad': bad, 'solvers': solvers}))\n")
    out = subprocess.run([sys.executable, "-c", code, str(E.CERT_DIR)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout)
    assert got == {"n": 8, "bad": [], "solvers": []}
