"""Proposition 1 without SymPy on the certify path: exact patterns, exact re-checks, the proof cache."""
import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

from gainsynth import patterns, symbolic
from gainsynth.exact_forms import Affine, ExactConstraint, exact_facial_reduction
from gainsynth.families.prop1 import symbolic as prop1_symbolic
from gainsynth.families.base import Verdict
from gainsynth.families.prop1 import Prop1Family
from gainsynth.families.prop1.lmi import Prop1Data, exact_structural_check, witness, witness_form_holds
from gainsynth.gains import DisturbanceBound, Gains

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def proof_cache(tmp_path, monkeypatch):
    """A private cache directory; the per-process memo of the proof is cleared around the test."""
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", str(tmp_path))
    prop1_symbolic.structural_proof.cache_clear()
    yield tmp_path
    prop1_symbolic.structural_proof.cache_clear()


@pytest.fixture
def derivations(monkeypatch):
    """Count the SymPy derivations of the structural proof."""
    calls = []
    real = prop1_symbolic.derive_structural_proof

    def counting():
        calls.append(1)
        return real()
    monkeypatch.setattr(prop1_symbolic, "derive_structural_proof", counting)
    return calls


def _certify(k=(30, 1, 0.5, 0.001)):
    prop1_symbolic.structural_proof.cache_clear()
    return Prop1Family().certify(Gains(*k), DisturbanceBound.with_defaults())


# ---- exact patterns without SymPy ---------------------------------------------------

@settings(max_examples=20, deadline=None)
@given(st.tuples(*(st.fractions(min_value=0, max_value=100, max_denominator=50) for _ in range(4))))
def test_exact_patterns_equal_the_symbolic_decomposition_at_rational_gains(k):
    dec = symbolic.paper_decomposition()
    sub = {s: sp.Rational(q.numerator, q.denominator) for s, q in zip(dec.k, k)}
    A, B = patterns.exact_patterns(k)
    for a, sa in zip(A, dec.A):
        assert a.tolist() == [[Fraction(str(x)) for x in row] for row in sa.subs(sub).tolist()]
    assert B.tolist() == [[Fraction(str(x)) for x in row] for row in dec.B.subs(sub).tolist()]
    assert all(isinstance(x, Fraction) for a in A for x in a.ravel())


def test_unsupported_coordinates_are_refused_without_sympy():
    with pytest.raises(patterns.DecompositionError):
        patterns.assemble([1, 1, 1, 1], chi=(("S", Fraction(-1, 2)), ("Z", 0)))


# ---- exact affine forms and the exact facial reduction ------------------------------

def test_affine_forms_are_exact_and_refuse_non_affine_products():
    x, y = Affine.var("x"), Affine.var("y")
    f = Fraction(1, 3) * x - 2 * y + 1
    assert f.coeffs == {"x": Fraction(1, 3), "y": -2} and f.const == 1
    assert (f - f).is_zero() and (f + 0) == f and f.substitute({"y": x}) == Fraction(-5, 3) * x + 1
    with pytest.raises(TypeError):
        x * y
    with pytest.raises(TypeError):
        x * 0.5                                     # a float would make the form inexact


def test_exact_facial_reduction_on_small_known_cases():
    x, y = Affine.var("x"), Affine.var("y")
    bad = [ExactConstraint("M", [[0, x], [x, y]]), ExactConstraint("Q", [[x]], strict=True)]
    assert exact_facial_reduction(bad)[0]
    ok = [ExactConstraint("M", [[-1, x], [x, -1]]), ExactConstraint("Q", [[y]], strict=True)]
    assert not exact_facial_reduction(ok)[0]
    const = [ExactConstraint("M", [[0, Affine(None, 2)], [Affine(None, 2), y]])]
    infeasible, reason = exact_facial_reduction(const)
    assert infeasible and "non-zero constant" in reason


@pytest.mark.parametrize("k", [(30, 1, 0.5, 0.001), (3, 0, 2, 0), (10, 0, 1, 0.5), (1e-3, 5, 1e3, 0)])
def test_exact_structural_check_and_witness_hold_for_these_gains(k):
    g = Gains(*k)
    assert exact_structural_check(Prop1Data(g, 0.7, 1.3, 0.6))[0]
    w = witness(g, 0.7)
    assert w.A1v_is_zero and w.form_identity_holds


def test_witness_form_fails_for_a_vector_outside_the_null_space():
    g = Gains(30, 1, 0.5, 0.001)
    assert witness_form_holds(g, witness(g, 1.0).v, 1)
    assert not witness_form_holds(g, [Fraction(1), 0, 0, 0], 1)       # A1 e1 != 0: P2 terms remain


def test_verify_data_rejects_a_vector_outside_the_null_space(paper_gains, paper_disturbance):
    fam = Prop1Family()
    data = {"kind": "prop1-infeasibility", "v": ["1", "0", "0", "0"], "gamma": "1"}
    assert fam.verify_data(data, paper_gains, paper_disturbance).verdict is Verdict.UNKNOWN
    good = fam.certificate_data(fam.certify(paper_gains, paper_disturbance), paper_gains, paper_disturbance)
    assert fam.verify_data(good, paper_gains, paper_disturbance).verdict is Verdict.INFEASIBLE


def test_symbolic_witness_identity_still_holds():
    assert prop1_symbolic.witness_identity()


# ---- the on-disk cache of the symbolic proof -----------------------------------------

def test_cached_and_uncached_paths_give_identical_results(proof_cache, derivations, monkeypatch):
    cold = _certify()
    assert len(derivations) == 1 and prop1_symbolic.proof_cache_file().is_file()
    warm = _certify()
    assert len(derivations) == 1                         # read from the file, not derived
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", "off")
    off = _certify()
    assert len(derivations) == 2
    assert cold.verdict is warm.verdict is off.verdict is Verdict.INFEASIBLE
    assert cold.reason == warm.reason == off.reason
    assert cold.evidence == warm.evidence == off.evidence
    assert warm.evidence["structural_infeasible"] is True
    assert warm.evidence["structural_proof"] == prop1_symbolic.derive_structural_proof().proof_lines()


def _corruptions(doc: dict, text: str) -> dict:
    """Damaged versions of a valid cache file (name -> file content)."""
    lying = json.loads(text)
    lying["payload"]["steps"][0][2] = "P1[1,1] = 0 because I say so"        # checksum no longer matches
    stale = json.loads(text)
    stale["payload"]["key"] = "0" * 64                                       # another source version
    stale["sha256"] = prop1_symbolic._checksum(stale["payload"])
    shape = json.loads(text)
    shape["payload"]["steps"] = "not a list"
    shape["sha256"] = prop1_symbolic._checksum(shape["payload"])
    return {"garbage": "\x00not json", "truncated": text[: len(text) // 2], "empty": "",
            "lying": json.dumps(lying), "stale": json.dumps(stale), "shape": json.dumps(shape),
            "list": "[1, 2, 3]"}


@pytest.mark.parametrize("kind", ["garbage", "truncated", "empty", "lying", "stale", "shape", "list"])
def test_a_corrupted_cache_file_is_ignored_and_rewritten(proof_cache, derivations, kind):
    reference = _certify()
    f = prop1_symbolic.proof_cache_file()
    text = f.read_text(encoding="utf-8")
    f.write_text(_corruptions(json.loads(text), text)[kind], encoding="utf-8")
    again = _certify()
    assert len(derivations) == 2                         # the damaged file was not trusted
    assert again.evidence == reference.evidence
    assert f.read_text(encoding="utf-8") == text         # and it was rewritten valid
    _certify()
    assert len(derivations) == 2


def test_an_edited_source_changes_the_cache_key(proof_cache, monkeypatch):
    key = prop1_symbolic.proof_cache_key()
    prop1_symbolic.proof_cache_key.cache_clear()
    real = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes",
                        lambda self: real(self) + (b"# edit" if self.name == "structural.py" else b""))
    try:
        assert prop1_symbolic.proof_cache_key() != key
    finally:
        prop1_symbolic.proof_cache_key.cache_clear()
    monkeypatch.undo()
    assert prop1_symbolic.proof_cache_key() == key


def test_an_unwritable_cache_is_no_cache(tmp_path, monkeypatch, derivations):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", str(blocker / "sub"))     # a file where a folder should be
    r = _certify()
    assert r.verdict is Verdict.INFEASIBLE and len(derivations) == 1
    prop1_symbolic.structural_proof.cache_clear()


def test_the_default_certify_path_imports_no_sympy_once_the_proof_is_cached(tmp_path):
    code = ("import sys\nfrom gainsynth.cli import main\n"
            "try:\n    main(['certify', '--k', '30', '1', '0.5', '0.001', '--no-sim'])\n"
            "except SystemExit as e:\n    code = e.code\n"
            "print('sympy' in sys.modules, code, file=sys.stderr)\n")
    env = dict(os.environ, GAINSYNTH_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT))
    runs = [subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
            for _ in range(2)]
    first, second = (r.stderr.strip().splitlines()[-1] for r in runs)
    assert first == "True 0"                             # cold cache: derived once by SymPy
    assert second == "False 0"                           # warm cache: no SymPy at all
    assert runs[0].stdout == runs[1].stdout


def test_numeric_patterns_are_the_exact_ones_rounded():
    A, B = patterns.numeric_patterns((30, 1, 0.5, 0.001))
    Ae, Be = patterns.exact_patterns((30, 1, 0.5, 0.001))
    assert all(np.array_equal(a, ae.astype(float)) for a, ae in zip(A, Ae)) and np.array_equal(B, Be.astype(float))


def test_memoised_exact_patterns_are_read_only():
    from gainsynth import patterns
    A, B = patterns.exact_patterns((30, 1, 0.5, 0.001))
    with pytest.raises(ValueError):
        A[0][0, 0] = Fraction(7)
    with pytest.raises(ValueError):
        B[0, 0] = Fraction(7)
    A2, _ = patterns.exact_patterns((Fraction(30), 1, Fraction(1, 2), 0.001))
    assert all((a == b).all() for a, b in zip(A, A2))


def test_memoised_tail_gives_the_full_reduction_and_system():
    """Psi2..Psi5 and their forced zeros are memoised by the exact A2..A5: the system and the
    facial reduction's verdict and reason equal those computed from scratch, gain set by gain set."""
    from gainsynth.exact_forms import ExactConstraint, exact_facial_reduction
    from gainsynth.families.prop1 import lmi as M
    from gainsynth.families.prop1.lmi import Prop1Data, exact_structural_check, exact_system
    from gainsynth.gains import Gains

    rng = np.random.default_rng(5)
    for _ in range(12):
        g = Gains(10 ** rng.uniform(0, 2), float(rng.choice([0.0, 10 ** rng.uniform(-2, 1)])),
                  10 ** rng.uniform(-1.3, 1.3), float(rng.choice([0.0, 10 ** rng.uniform(-4, 0.7)])))
        data = Prop1Data(g, 0.7, 1.3, 0.6)
        M._TAILS.clear()
        fresh_sys = exact_system(g, 0.7, 1.3, 0.6)               # builds the tail
        cached_sys = exact_system(g, 0.7, 1.3, 0.6)              # reuses it
        assert all((a == b).all() for a, b in zip(fresh_sys[0], cached_sys[0]))
        cons = [ExactConstraint(f"Psi{i + 1}", m.tolist()) for i, m in enumerate(fresh_sys[0])]
        cons.append(ExactConstraint("P1", fresh_sys[1].tolist(), strict=True))
        assert exact_structural_check(data, cached_sys) == exact_facial_reduction(cons)
