"""Strict, bounded parsing of untrusted input (gainsynth._strict; trust issue #16, attack classes 5 and 6).

Every denial-of-service input finishes, with a one-line ``BadInputError`` (exit 2), or, inside
one method's data, that method re-deriving ``unknown`` with the field named (exit 1).  The
inputs that used to hang for hours (``Fraction("1e999999999")``) run in a subprocess with a
generous timeout (:func:`cli_batch`), so a regression fails the test instead of hanging the suite.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from gainsynth._strict import (MAX_DEPTH, MAX_DIGITS, MAX_JSON_BYTES, check_toml_text, load_json, load_toml,
                               parse_number, parse_rational, rational_matrix, rational_vector, rationals_from_json)
from gainsynth.errors import BadInputError

ROOT = Path(__file__).resolve().parents[1]
HUGE = ["1e999999999", "1/1e9999", "1" * 10**6]     # hours of Fraction(), 10^9999, a million digits

_BATCH = r"""
import contextlib, io, json, sys
from gainsynth.cli import main
res = []
for argv in json.load(open(sys.argv[1])):
    o, e = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        try:
            main(argv)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    res.append([code, o.getvalue(), e.getvalue()])
print(json.dumps(res))
"""


def cli_batch(runs: list[list], tmp_path: Path, timeout: float = 120) -> list[tuple[int, str, str]]:
    """Run several CLI invocations in one fresh interpreter, killed after ``timeout`` seconds.

    One interpreter start for the whole batch (the box is shared); a hang regression fails the
    calling test with TimeoutExpired instead of hanging the suite.
    """
    spec = tmp_path / "batch.json"
    spec.write_text(json.dumps([[str(a) for a in argv] for argv in runs]))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", _BATCH, str(spec)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return [tuple(r) for r in json.loads(proc.stdout.strip().splitlines()[-1])]


def one_line_error(err: str, *needles: str) -> bool:
    lines = err.strip().splitlines()
    return len(lines) == 1 and lines[0].startswith("error: ") and all(n in lines[0] for n in needles)


# ---- parse_rational ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [("30", Fraction(30)), ("-1/30", Fraction(-1, 30)), ("+7/2", Fraction(7, 2)),
                                         ("0", Fraction(0)), ("007/010", Fraction(7, 10)), (12, Fraction(12)),
                                         ("9" * MAX_DIGITS, Fraction(int("9" * MAX_DIGITS)))])
def test_parse_rational_accepts_what_gainsynth_writes(text, value):
    assert parse_rational(text, field="f") == value


@pytest.mark.parametrize("bad", [*HUGE, "9" * (MAX_DIGITS + 1), "1/" + "9" * (MAX_DIGITS + 1), 10**MAX_DIGITS,
                                 "1/0", "3/000", "1.5", "1e3", " 1", "1 ", "1\n", "", "/", "1/", "/2", "1/-2",
                                 "--1", "0x10", "1_000", "\u0663", "inf", "nan", True, False, 1.5, None, [1], {"q": "1"}])
def test_parse_rational_refuses_everything_else_naming_the_field(bad):
    with pytest.raises(BadInputError) as exc:
        parse_rational(bad, field="gains_exact.k1")
    msg = str(exc.value)
    assert msg.startswith("gains_exact.k1: ") and "\n" not in msg and len(msg) < 200


_GRAMMAR = re.compile(r"[+-]?[0-9]{1,%d}(/[0-9]{1,%d})?" % (MAX_DIGITS, MAX_DIGITS), re.ASCII)
_CAP = 10**MAX_DIGITS - 1


@settings(max_examples=200, deadline=None)
@given(st.integers(-_CAP, _CAP), st.integers(1, _CAP))
def test_parse_rational_round_trips_str_of_every_fraction_within_the_cap(n, d):
    q = Fraction(n, d)
    assert parse_rational(str(q), field="f") == q
    assert parse_rational(q, field="f") == q


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(), st.from_regex(r"\A[+\-]?[0-9]{0,4}([./eE_ x][+\-]?[0-9]{0,4})?\Z"),
                 st.text(alphabet="0123456789/+-.e ", max_size=12)))
def test_parse_rational_any_text_is_a_fraction_or_bad_input_never_another_error(text):
    if _GRAMMAR.fullmatch(text) and not re.fullmatch(r".*/0+", text):
        assert parse_rational(text, field="f") == Fraction(text)
    else:
        with pytest.raises(BadInputError):
            parse_rational(text, field="f")


@pytest.mark.parametrize("value", [0, -3, 0.5, 1e308])
def test_parse_number_accepts_finite_numbers(value):
    assert parse_number(value, field="L") == float(value)


@pytest.mark.parametrize("bad", [True, False, "0.5", "nan", None, float("nan"), float("inf"), -float("inf"),
                                 10**400, [0.5]])
def test_parse_number_refuses_bools_strings_and_non_finite(bad):
    with pytest.raises(BadInputError, match="^disturbance.L: expected a finite number"):
        parse_number(bad, field="disturbance.L")


def test_rational_matrix_checks_the_shape_before_any_entry():
    assert rational_matrix([["1", "1/2"], ["0", 3]], field="P", shape=(2, 2)) == [[1, Fraction(1, 2)], [0, 3]]
    big = [["1e999999999"] * 200 for _ in range(200)]
    for bad, needle in [(big, "3x3"), ([["1"] * 3] * 2, "3x3"), ([["1"] * 3, ["1"] * 2, ["1"] * 3], "3 entries"),
                        ("P", "3x3"), ([["1", "1", "x"]] * 3, "P[0][2]")]:
        with pytest.raises(BadInputError, match=re.escape(needle)):
            rational_matrix(bad, field="P", shape=(3, 3))
    with pytest.raises(BadInputError, match="expected 4 entries"):
        rational_vector(["1"] * 5, field="v", length=4)


# ---- rationals_from_json --------------------------------------------------------------------------

def test_rationals_from_json_inverts_to_jsonable():
    from gainsynth.families.ellipsoid.exact import from_jsonable, to_jsonable
    x = {"P": [[Fraction(1, 3), Fraction(-2)], [Fraction(0), Fraction(10**150, 7)]], "form": "3-state", "n": 3}
    assert rationals_from_json(to_jsonable(x), field="d") == x
    assert from_jsonable(to_jsonable(x)) == x


@pytest.mark.parametrize("bad", HUGE + ["1.5", "1/0", 1.5, True, None])
def test_rationals_from_json_refuses_a_bad_q_naming_its_path(bad):
    with pytest.raises(BadInputError, match=re.escape("d.tau[1].q: ")):
        rationals_from_json({"tau": [{"q": "1"}, {"q": bad}]}, field="d")


@pytest.mark.parametrize("plain", HUGE + ["30", "-1/30", " 1 ", "1_0", "1.5", "1/1e9", "\u0663"])
def test_rationals_from_json_refuses_numbers_stored_as_plain_strings(plain):
    """The writer stores every rational as {"q": ...}: a number-string is a forgery that Fraction() could choke on."""
    with pytest.raises(BadInputError, match=re.escape("d.L: a number stored as a plain string")):
        rationals_from_json({"form": "3-state", "L": plain}, field="d")
    assert rationals_from_json({"L": plain}, field="d", numeric_strings=True) == {"L": plain}


def test_rationals_from_json_keeps_the_names_genuine_files_hold():
    names = {"form": ["2-state", "3-state", "energy", "gsta", "region"], "kind": "certificate", "variant": "curve"}
    assert rationals_from_json(names, field="d") == names


def test_rationals_from_json_caps_depth_and_size():
    deep: object = {"q": "1"}
    for _ in range(MAX_DEPTH + 5):
        deep = [deep]
    with pytest.raises(BadInputError, match="nested deeper"):
        rationals_from_json(deep, field="d")
    with pytest.raises(BadInputError, match="more than 100 values"):
        rationals_from_json([{"q": "1"}] * 200, field="d", max_nodes=100)


# ---- load_json ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, needle", [
    ('{"a": 1, "a": 2}', "duplicate key 'a'"),
    ('{"a": {"b": 1, "c": [{"d": 1, "d": 1}]}}', "duplicate key 'd'"),
    ('{"a": NaN}', "NaN is not a JSON number (line 1)"),
    ('{"a":\n [1, Infinity]}', "Infinity is not a JSON number (line 2)"),
    ('{"a": -Infinity}', "-Infinity is not a JSON number"),
    ('{"a": 1e999999999}', "out of range"),
    ('{"a": ' + "1" * 10**6 + "}", "integer of 1000000 digits"),
    ("[" * 100_000 + "]" * 100_000, f"nested deeper than {MAX_DEPTH} levels"),
    ('{"a": ' + "[" * 100_000, f"nested deeper than {MAX_DEPTH} levels"),
    (b'{"a": "\xff"}', "not a text (UTF-8) file (byte 7)"),
    ('{"a": 1,\n "b": }', "not valid JSON (line 2"),
    (" " * (MAX_JSON_BYTES + 1), "too large"),
])
def test_load_json_refuses_with_one_line_naming_the_source(text, needle):
    with pytest.raises(BadInputError) as exc:
        load_json(text, source="cert.json")
    msg = str(exc.value)
    assert msg.startswith("cert.json: ") and needle in msg and "\n" not in msg


def test_load_json_brackets_inside_strings_do_not_count_as_depth():
    doc = {"s": "[" * 1000 + '\\"{' * 1000, "t": [[["x"]]]}
    assert load_json(json.dumps(doc), source="s") == doc


_JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.text(max_size=8)
                     | st.floats(allow_nan=False, allow_infinity=False),
                     lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=4), c, max_size=4),
                     max_leaves=30)


@settings(max_examples=150, deadline=None)
@given(_JSON)
def test_load_json_round_trips_every_finite_document(doc):
    assert load_json(json.dumps(doc), source="s") == doc


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=60), st.text(alphabet='[]{}",:0123456789.eE-+ aNInfity\\', max_size=60),
                 st.binary(max_size=40)))
def test_load_json_any_input_is_a_document_or_bad_input_never_another_error(text):
    try:
        load_json(text, source="s")
    except BadInputError as exc:
        assert "\n" not in str(exc)


# ---- TOML ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text", ["a = " + "[" * 5000 + "]" * 5000, "a = " + "{b = " * 5000 + "1" + "}" * 5000])
def test_toml_nested_5000_deep_is_bad_input(text):
    with pytest.raises(BadInputError, match="nested deeper than"):
        load_toml(text, source="g.toml")


def test_toml_guard_ignores_brackets_in_strings_and_comments_and_caps_size():
    text = 'a = "' + "[" * 500 + '"\nb = \'' + "{" * 500 + "'\n# " + "[" * 500 + '\nc = """\n' + "[" * 500 + '\n"""\n'
    assert load_toml(text, source="g.toml")["a"] == "[" * 500
    with pytest.raises(BadInputError, match="too large"):
        check_toml_text("#" * (2**20 + 1), source="g.toml")


@pytest.mark.parametrize("command", ["check", "sweep"])
def test_cli_toml_nested_5000_deep_is_exit_2_one_line(command, run_cli, tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("k1 = " + "[" * 5000 + "]" * 5000 + "\n")
    argv = [f] if command == "check" else ["--grid", f, "--out", tmp_path / "o", "--executor", "inline"]
    code, _, err = run_cli(command, *argv)
    assert code == 2 and one_line_error(err, "deep.toml", "nested deeper than")


# ---- sweep --resume on a poisoned row -------------------------------------------------------------

def test_sweep_resume_on_poisoned_rows_finishes_and_rederives_unknown(run_cli, tmp_path):
    args = ["sweep", "--k1", "30", "--k2", "1", "--k3", "0.5", "--k4", "0.001", "-m", "prop1", "--require", "prop1",
            "--executor", "inline", "--no-report", "--no-progress"]
    outs = []
    for i, bad in enumerate(HUGE):
        out = tmp_path / f"o{i}"
        code, _, err = run_cli(*args, "--out", out)
        assert code == 0, err
        res = out / "results.jsonl"
        row = json.loads(res.read_text())
        assert row["methods"]["prop1"]["verdict"] == "infeasible"
        row["methods"]["prop1"]["certificate"]["v"][0] = bad
        res.write_text(json.dumps(row) + "\n")
        outs.append(out)
    results = cli_batch([[*args, "--out", o, "--resume", "--json"] for o in outs], tmp_path)
    from gainsynth.sweep import row_verdicts
    for (code, stdout, err), out in zip(results, outs):
        assert code == 1, err
        summary = json.loads(stdout)
        assert summary["verdicts"] == {"prop1": {"contradicted": 1}}
        v = row_verdicts(json.loads((out / "results.jsonl").read_text()))["prop1"]   # finished above: no hang
        assert v.verdict == "unknown" and "prop1.v[0]" in v.detail


@pytest.mark.parametrize("line, needle", [
    ('{"index": 0, "index": 1}', "duplicate key 'index'"),
    ('{"index": 0, "x": NaN}', "NaN is not a JSON number"),
    ('{"index": true}', "not a sweep record"),
])
def test_results_file_with_duplicate_keys_or_nan_is_corrupt(tmp_path, line, needle):
    from gainsynth.sweep.store import load_results
    p = tmp_path / "results.jsonl"
    p.write_text(line + "\n")
    with pytest.raises(BadInputError, match=re.escape(needle)) as exc:
        load_results(p)
    assert "line 1" in str(exc.value)


@pytest.mark.parametrize("command", ["resume", "report"])
def test_sweep_json_with_a_duplicate_key_is_exit_2(run_cli, tmp_path, command):
    out = tmp_path / "o"
    args = ["sweep", "--k1", "30", "--k2", "1", "--k3", "0.5", "--k4", "0.001", "-m", "prop1", "--require", "prop1",
            "--executor", "inline", "--no-report", "--no-progress", "--out", out]
    assert run_cli(*args)[0] == 0
    spec = out / "sweep.json"
    spec.write_text(spec.read_text().replace("{", '{"format": "gainsynth-sweep/1",', 1))
    code, _, err = run_cli(*args, "--resume") if command == "resume" else run_cli("report", out)
    assert code == 2 and one_line_error(err, "sweep.json", "duplicate key 'format'"), err


@pytest.mark.parametrize("field, value", [("k1", "30"), ("k3", True), ("L", "0.6"), ("L_dot", False)])
def test_a_row_with_strings_or_bools_for_numbers_proves_nothing(field, value):
    from gainsynth.sweep import row_verdicts
    row = {"gains": {"k1": 30.0, "k2": 1.0, "k3": 0.5, "k4": 0.001}, "disturbance": {"L": 0.6, "L_dot": 2.1},
           "methods": {"prop1": {"verdict": "infeasible",
                                 "certificate": {"kind": "prop1-infeasibility", "v": ["1", "-1/30", "50/3", "140/3"],
                                                 "gamma": "1"}}}}
    assert row_verdicts(row)["prop1"].verdict == "infeasible"            # the genuine row re-derives
    (row["gains"] if field.startswith("k") else row["disturbance"])[field] = value
    v = row_verdicts(row)["prop1"]
    assert v.verdict == "unknown" and "malformed" in v.detail
