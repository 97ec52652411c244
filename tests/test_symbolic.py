"""The decomposition (47) is derived, verified symbolically, and checked numerically."""
import numpy as np
import pytest
import sympy as sp

from gainsynth import symbolic
from gainsynth.closed_loop import rhs
from gainsynth.gains import Gains


def test_identity_simplifies_to_zero():
    dec = symbolic.paper_decomposition()
    assert symbolic.verify_identity(dec).is_zero_matrix


def test_identity_check_detects_a_wrong_decomposition():
    dec = symbolic.paper_decomposition()
    A = list(dec.A)
    A[1] = A[1] + sp.Matrix(4, 4, lambda i, j: 1 if (i, j) == (0, 3) else 0)  # double A2's entry
    bad = symbolic.Decomposition(dec.chi, dec.xi_bar, dec.weights, tuple(A), dec.B, dec.k)
    assert not symbolic.verify_identity(bad).is_zero_matrix


def _chi(S, Z):
    n = np.linalg.norm(S)
    return np.concatenate([S / np.sqrt(n), S / n, S, Z])


def _xi_bar(S, xi):
    n = np.linalg.norm(S)
    SS = np.outer(S, S)
    return np.concatenate([xi, xi / np.sqrt(n), xi / n, SS @ xi / n**2.5, SS @ xi / n**3])


@pytest.mark.parametrize("seed", range(5))
def test_decomposition_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    g = Gains(*rng.uniform(0.1, 5, 4))
    S, Z, xi = rng.standard_normal((3, 3))
    h = 1e-6
    dS, dZ = rhs(S, Z, xi, g)
    fd = (_chi(S + h * dS, Z + h * dZ) - _chi(S - h * dS, Z - h * dZ)) / (2 * h)
    A, B = symbolic.numeric_patterns(g.as_tuple())
    I3 = np.eye(3)
    n = np.linalg.norm(S)
    chi = _chi(S, Z)
    SS = np.kron(np.eye(4), np.outer(S, S))
    model = (np.kron(A[0], I3) @ chi + np.kron(A[1], I3) @ chi / np.sqrt(n) + np.kron(A[2], I3) @ chi / n
             + np.kron(A[3], I3) @ (SS @ chi) / n**2.5 + np.kron(A[4], I3) @ (SS @ chi) / n**3
             + np.kron(B, I3) @ _xi_bar(S, xi))
    np.testing.assert_allclose(model, fd, rtol=1e-6, atol=1e-6)


def test_a1_second_block_row_is_zero_for_symbolic_gains():
    A1 = symbolic.paper_decomposition().A[0]
    assert all(sp.simplify(x) == 0 for x in A1.row(1))


def test_unsupported_coordinates_are_refused():
    with pytest.raises(symbolic.DecompositionError):
        symbolic.decompose(chi=(("S", -sp.Rational(1, 2)), ("Z", 0)))  # S n^-1 terms have no block


def test_exact_and_float_patterns_agree():
    k = (30, 1, 0.5, 0.001)
    A, B = symbolic.numeric_patterns(k)
    Ae, Be = symbolic.exact_patterns(Gains(*k).as_fractions())
    for a, ae in zip(A, Ae):
        np.testing.assert_allclose(a, ae.astype(float))
    np.testing.assert_allclose(B, Be.astype(float))
