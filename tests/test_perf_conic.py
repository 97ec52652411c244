"""The ellipsoid's conic data: the affine fast path equals the general assembly, the shared
machinery reproduces the block builder, and the duck-typed CSC is what Clarabel reads."""
import numpy as np
import pytest

from gainsynth import conic as K
from gainsynth.families.ellipsoid import sdp as C
from gainsynth.families.ellipsoid import S0


def _dense(A: K._CSC) -> np.ndarray:
    D = np.zeros(A.shape)
    for j in range(A.shape[1]):
        sl = slice(A.indptr[j], A.indptr[j + 1])
        D[A.indices[sl], j] = A.data[sl]
    return D


@pytest.fixture(scope="module")
def sdp():
    return C.ConicEllipsoidSDP((S0, S0 * S0 * 3, 1), C.form_for("3-state", False, False), 2)


def test_fast_path_data_equals_the_general_assembly(sdp):
    rng = np.random.default_rng(0)
    for _ in range(20):
        th = np.abs(rng.normal(size=C.N_THETA))
        for kw in (dict(level=float(rng.uniform(1.1, 3))), dict(lam_fixed=float(rng.uniform(1e-6, 1e-2)))):
            q, A, b, cones, fixed, val = sdp.assemble(th, **kw)
            Af, bf, cf = sdp._fast_data(th, fixed, val)
            np.testing.assert_allclose(_dense(Af), A, rtol=0, atol=1e-14 * np.abs(A).max())
            np.testing.assert_allclose(bf, b, rtol=0, atol=1e-14 * max(1.0, np.abs(b).max()))
            assert [str(c) for c in cf] == [str(c) for c in cones]


def test_fast_and_general_paths_reach_the_same_optimum(sdp):
    th = np.array([0.5, 0.8, 0.1, 0.4, 0.01])
    st1, v1, lam1, _ = sdp.solve(th, level=1.3)
    st2, v2, lam2, _ = sdp.solve(th, level=1.3, weights={})          # weights force the general path
    assert st1 == st2 == "Solved"
    assert lam1 == pytest.approx(lam2, rel=1e-6, abs=1e-10)
    assert v1["x"][sdp.i_t] == 1.3                                      # the fixed level is reported


def test_csc_from_dense_round_trips():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(7, 5)) * (rng.random((7, 5)) < 0.4)
    S = K._CSC.from_dense(A)
    np.testing.assert_array_equal(_dense(S), A)
    np.testing.assert_array_equal(S.to_scipy().toarray(), A)


def test_extract_bilinear_rejects_a_non_bilinear_builder():
    def quadratic(theta, v):
        return {"x": np.array([[theta[0] * theta[0] + v[0]]])}
    with pytest.raises(AssertionError):
        K.extract_bilinear(quadratic, ("x",), 1, 1)


def test_extract_bilinear_recovers_known_tensors():
    rng = np.random.default_rng(5)
    C0, Cm, G0, Gm = rng.normal(size=(2, 2)), rng.normal(size=(3, 2, 2)), rng.normal(size=(4, 2, 2)), \
        rng.normal(size=(3, 4, 2, 2))

    def ev(theta, v):
        return {"b": C0 + np.tensordot(theta, Cm, 1) + np.tensordot(v, G0, 1)
                + np.einsum("m,i,mijk->jk", theta, v, Gm)}
    parts = K.extract_bilinear(ev, ("b",), 3, 4)
    for got, want in zip(parts, (C0, Cm, G0, Gm)):
        np.testing.assert_allclose(got["b"], want, atol=1e-12)


def test_independent_rows_matches_pivoted_qr_rank_and_span():
    sla = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(11)
    for _ in range(60):
        m, n, r = int(rng.integers(1, 8)), int(rng.integers(3, 12)), int(rng.integers(1, 5))
        A = rng.normal(size=(m, r)) @ rng.normal(size=(r, n))          # rank <= r, dependent rows
        if rng.random() < 0.5:
            A[0] = 0.0                                                  # a zero row is dropped
        b = A @ rng.normal(size=n)                                      # consistent right-hand side
        As, bs = K.independent_rows(A, b)
        nrm = np.linalg.norm(A, axis=1)
        An = A[nrm > 0] / nrm[nrm > 0, None]
        if An.shape[0] == 0:
            assert As.shape[0] == 0
            continue
        _, R, _ = sla.qr(An.T, mode="economic", pivoting=True)
        d = np.abs(np.diag(R))
        rank = int(np.sum(d > 1e-10 * max(1.0, d[0])))
        assert As.shape[0] == rank == np.linalg.matrix_rank(An, tol=1e-9)
        assert np.linalg.matrix_rank(np.vstack([As, An]), tol=1e-9) == rank     # same row space
        x = np.linalg.lstsq(As, bs, rcond=None)[0]
        np.testing.assert_allclose(An @ x, b[nrm > 0] / nrm[nrm > 0], atol=1e-8)   # same solutions
