"""The independent verification layer."""
from fractions import Fraction

import numpy as np
import sympy as sp
from hypothesis import given, settings, strategies as st

from gainsynth.verify import (exact_check, exact_fraction, float_check, fractions_from_json,
                              fractions_to_json, ldl_psd, to_fraction)
import ast
import pathlib


def test_verify_module_does_not_import_a_solver():
    src = pathlib.Path(__import__("gainsynth.verify").verify.__file__).read_text()
    mods = {a.name.split(".")[0] for n in ast.walk(ast.parse(src)) if isinstance(n, (ast.Import, ast.ImportFrom))
            for a in (n.names if isinstance(n, ast.Import) else [ast.alias(n.module or "")])}
    assert not mods & {"cvxpy", "clarabel", "scs"}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-4, 4), min_size=16, max_size=16), st.integers(0, 4))
def test_ldl_agrees_with_exact_eigenvalues(entries, shift):
    B = sp.Matrix(4, 4, entries)
    M = B * B.T - shift * sp.eye(4)
    ok, _ = ldl_psd(np.array(M.tolist(), dtype=object))
    # independent criterion: symmetric M is PSD iff every principal minor is >= 0
    import itertools
    minors_ok = all(M.extract(list(c), list(c)).det() >= 0
                    for r in range(1, 5) for c in itertools.combinations(range(4), r))
    assert ok == minors_ok


def test_exact_check_rejects_what_float_eigenvalues_accept_at_the_margin():
    """A matrix whose exact smallest eigenvalue is just below the margin, while float64 says above."""
    m = 1e-7
    hits = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        Q, _ = np.linalg.qr(rng.standard_normal((4, 4)))
        M = Q @ np.diag([m * (1 - 1e-10), 1e3, 2e3, 5e3]) @ Q.T
        M = (M + M.T) / 2
        if not float_check({"P": (M, ">=0")}, abs_margin=m).passed:
            continue
        ex = exact_check({"P": (exact_fraction(M), ">=0")}, Fraction(m))
        # independent: the exact eigenvalue of M - m I is negative (high-precision SymPy)
        import mpmath
        with mpmath.workdps(60):
            Mm = mpmath.matrix([[mpmath.mpf(Fraction(v).numerator) / Fraction(v).denominator for v in row]
                                for row in M])
            lam = min(mpmath.eigsy(Mm, eigvals_only=True)) - mpmath.mpf(Fraction(m).numerator) / Fraction(m).denominator
        assert ex.passed == (lam >= 0)        # the exact check is right every time
        hits += not ex.passed                  # ... including where float64 was fooled
    assert hits >= 3, "float64 should have been fooled at least a few times"


def test_exact_check_accepts_a_clear_certificate():
    M = exact_fraction(np.array([[2.0, 0.5], [0.5, 1.0]]))
    assert exact_check({"P": (M, ">=0")}, Fraction(1, 10)).passed
    assert exact_check({"N": (-M, "<=0")}, Fraction(1, 10)).passed


def test_rational_json_round_trip():
    x = to_fraction(np.array([[1 / 3, 0.25], [2.5, -7.0]]))
    assert (fractions_from_json(fractions_to_json(x)) == x).all()


def test_float_check_rejects_nan_and_reports_failures():
    fc = float_check({"bad": (np.array([[np.nan]]), "<=0"), "pos": (np.eye(2), "<=0")})
    assert not fc.passed and len(fc.failures()) == 2


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-3, 3), min_size=12, max_size=12))
def test_exact_nullspace_agrees_with_sympy(entries):
    from gainsynth.verify import exact_nullspace
    M = sp.Matrix(3, 4, entries)
    basis = exact_nullspace(np.array(M.tolist(), dtype=object))
    assert len(basis) == len(M.nullspace())
    for v in basis:
        assert M * sp.Matrix([sp.Rational(x.numerator, x.denominator) for x in v]) == sp.zeros(3, 1)
