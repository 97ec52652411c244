"""The integer (fraction-free) exact check gives the verdicts of the rational LDL^T, always.

Compared on random, rank-deficient, near-singular and indefinite-by-a-hair matrices with
(1) the rational LDL^T :func:`ldl_psd` (the former exact check, kept as the reference) and
(2) the definition: a symmetric matrix is PSD iff every principal minor is >= 0.
"""
import itertools
import random
from fractions import Fraction

import numpy as np
import pytest

from gainsynth.verify import exact_check, integer_scaled, ldl_psd, ldl_psd_int, psd_with_margin


def _det(M):
    """Exact determinant (Fraction Gaussian elimination)."""
    A = [[Fraction(v) for v in row] for row in M]
    n, det = len(A), Fraction(1)
    for k in range(n):
        p = next((i for i in range(k, n) if A[i][k] != 0), None)
        if p is None:
            return Fraction(0)
        if p != k:
            A[k], A[p] = A[p], A[k]
            det = -det
        det *= A[k][k]
        for i in range(k + 1, n):
            f = A[i][k] / A[k][k]
            for j in range(k, n):
                A[i][j] -= f * A[k][j]
    return det


def _psd_by_minors(M) -> bool:
    n = len(M)
    return all(_det([[M[i][j] for j in S] for i in S]) >= 0
               for r in range(1, n + 1) for S in itertools.combinations(range(n), r))


def _old_exact(M, sense, margin):
    """The former exact check of one block: rational symmetrisation, margin, rational LDL^T."""
    n = len(M)
    T = [[(Fraction(M[i][j]) + Fraction(M[j][i])) / 2 for j in range(n)] for i in range(n)]
    if sense == "<=0":
        T = [[-v for v in row] for row in T]
    for i in range(n):
        T[i][i] -= margin
    return ldl_psd(np.array(T, dtype=object))


def _random_rational(rng, den=10**6):
    return Fraction(rng.randint(-den, den), rng.randint(1, den))


def _cases(seed=0, count=150):
    rng = random.Random(seed)
    for t in range(count):
        n = rng.randint(1, 6)
        kind = t % 5
        if kind == 0:                          # random symmetric (mostly indefinite)
            A = [[_random_rational(rng) for _ in range(n)] for _ in range(n)]
            M = [[A[i][j] + A[j][i] for j in range(n)] for i in range(n)]
        else:                                  # Gram matrices B B^T: PSD, rank r <= n
            r = rng.randint(0, n) if kind in (1, 2) else n
            B = [[_random_rational(rng, 50) for _ in range(r)] for _ in range(n)]
            M = [[sum((B[i][q] * B[j][q] for q in range(r)), Fraction(0)) for j in range(n)] for i in range(n)]
            if kind == 3:                      # near-singular: shift the smallest eigenvalue to ~ +-1e-15
                w = np.linalg.eigvalsh(np.array(M, dtype=float)).min() if n else 0.0
                shift = Fraction(w).limit_denominator(10**18) - Fraction(rng.choice([-1, 1]), 10**15)
                M = [[M[i][j] - (shift if i == j else 0) for j in range(n)] for i in range(n)]
            if kind == 4 and n > 1:            # indefinite by a hair: perturb one off-diagonal pair
                e = Fraction(1, 10**30)
                M[0][1] += e
                M[1][0] += e
        yield M


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_integer_ldl_matches_rational_ldl_and_principal_minors(seed):
    n_psd = n_not = 0
    for M in _cases(seed):
        N, D = integer_scaled(M)
        assert D > 0 and all(Fraction(N[i][j], D) == M[i][j] for i in range(len(M)) for j in range(len(M)))
        new = ldl_psd_int(N)
        old = ldl_psd(np.array(M, dtype=object))
        assert new == old, M
        assert new[0] == _psd_by_minors(M), M
        n_psd += new[0]
        n_not += not new[0]
    assert n_psd > 20 and n_not > 20          # both verdicts are exercised


@pytest.mark.parametrize("seed", [3, 4])
def test_margin_check_matches_the_former_exact_check(seed):
    rng = random.Random(seed)
    for M in _cases(seed, 100):
        margin = Fraction(rng.choice([0, 1, 7]), rng.choice([1, 10**6, 10**12]))
        for sense in ("<=0", ">=0"):
            assert psd_with_margin(np.array(M, dtype=object), sense, margin) == _old_exact(M, sense, margin)


def test_asymmetric_blocks_are_checked_on_their_symmetric_part():
    M = np.array([[Fraction(2), Fraction(3)], [Fraction(-1), Fraction(2)]], dtype=object)   # sym part [[2,1],[1,2]]
    assert exact_check({"M": (M, ">=0")}, Fraction(1)).passed
    assert not exact_check({"M": (M, ">=0")}, Fraction(3, 2)).passed
    assert _old_exact(M.tolist(), ">=0", Fraction(3, 2)) == psd_with_margin(M, ">=0", Fraction(3, 2))


def test_failing_pivot_is_reported():
    M = np.array([[1, 0, 0], [0, 1, 0], [0, 0, -1]], dtype=object)
    ex = exact_check({"X": (M, ">=0")}, Fraction(0))
    assert not ex.passed and ex.failures == ["X: exact LDL^T fails at pivot 2"]


def test_zero_pivot_with_nonzero_column_fails_and_zero_block_passes():
    assert ldl_psd_int([[0, 1], [1, 5]]) == (False, 0)
    assert ldl_psd_int([[0, 0], [0, 5]]) == (True, None)
    assert ldl_psd_int([]) == (True, None)
    with pytest.raises(ValueError):
        ldl_psd_int([[1, 2], [3, 4]])


# ------------------------------------------------------------------ GMP rationals in the re-check
def test_gmp_rationals_rebuild_the_same_blocks_and_verdicts():
    """The whole-space re-check converts the certificate's Fractions to gmpy2 mpq: the blocks it rebuilds
    are entry for entry the Fraction ones, and so are the verdicts (also for a broken certificate)."""
    from gainsynth._rational import fast_rationals, mpq
    from gainsynth.families.ellipsoid import exact as X
    from gainsynth.families.ellipsoid import EllipsoidFamily
    from gainsynth.families.ellipsoid.forms.registry import FORMS, recheck
    from gainsynth.gains import DisturbanceBound, Gains

    for k in [(30, 1, 0.5, 0.001), (14, 1, 5, 0.001), (10, 0, 1, 0)]:
        ex = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(0.6062, None)).certificate.exact
        args = (ex["k"], ex["L"] ** 2, ex["alpha1"], ex["alpha2"], ex["P"], ex["tau"], ex["N1"], ex["N2"],
                ex["x_scale"], ex["fw"], ex["fu"], ex["P_scale"])
        bq = X.build_check_blocks(*args)
        bm = X.build_check_blocks(*fast_rationals(args))
        assert isinstance(bm["weighted"][0][0, 0], type(mpq(1)))
        for name in bq:
            assert (bq[name][0] == bm[name][0]).all(), name
        form = FORMS[ex["form"]]
        assert recheck(form, ex).passed
        broken = dict(ex, alpha1=ex["alpha1"] * 40)            # far too fast a decay claimed
        assert not recheck(form, broken).passed


def test_exact_checks_refuse_rounded_numbers():
    from gainsynth.families._blocks import to_array
    with pytest.raises(TypeError):
        to_array([[Fraction(1, 3), 0.5], [0.5, Fraction(1)]])
    with pytest.raises(TypeError):
        exact_check({"M": (np.array([[1.0, 0.0], [0.0, 1.0]]), ">=0")}, Fraction(0))
    assert exact_check({"M": (to_array([[Fraction(1), 0], [0, Fraction(1, 2)]]), ">=0")}, Fraction(0)).passed
