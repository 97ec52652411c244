"""Compiled conic programs for Clarabel, shared by the ellipsoid and finite-time families.

* block models bilinear in (theta, v), extracted from a family's own block builder at unit
  vectors and checked at a random point (:func:`extract_bilinear`, :func:`compile_bilinear`),
  cached on disk per machine (safe to delete; a stale or damaged file fails the check and is
  rebuilt);
* the rows of a PSD block in Clarabel's scaled-svec order (:class:`SvecRows`), a minimal CSC
  matrix (:class:`_CSC`), independent equality rows (:func:`independent_rows`);
* one Clarabel call with this project's settings (:func:`clarabel_solve`): the status string is
  returned, never trusted here (the families use ``Solved`` only, and re-check every candidate).

Nothing here knows a certificate; nothing here certifies anything.
"""
from __future__ import annotations

import hashlib
import io
import math
import time
from pathlib import Path

import numpy as np

from gainsynth._io import atomic_write
from gainsynth._paths import cache_dir
from gainsynth.errors import BadInputError
from gainsynth.solve import CLARABEL_COMPILED


def independent_rows(A, b, tol=1e-10):
    """Row-normalised, linearly independent subset of A v = b (pivoted QR on A^T)."""
    if A.shape[0] == 0:
        return A, b
    nrm = np.linalg.norm(A, axis=1)
    nz = nrm > 0
    A, b, nrm = A[nz] / nrm[nz, None], b[nz] / nrm[nz], nrm[nz]
    if A.shape[0] == 0:
        return A, b
    piv, d = pivoted_gram_schmidt(A)
    rank = int(np.sum(d > tol * max(1.0, d[0])))
    sel = np.sort(piv[:rank])
    return A[sel], b[sel]


def pivoted_gram_schmidt(A) -> tuple:
    """Row pivots and |R_kk| of QR with column pivoting of A^T (Businger-Golub), in numpy.

    At each step the row with the largest residual norm (the first of equal ones) is taken and
    the others are orthogonalised against it (twice, for stability): LAPACK geqp3's pivoting
    rule, without importing scipy.linalg (~0.3 s) on the certify path."""
    R = np.array(A, dtype=float)
    n = R.shape[0]
    left = list(range(n))
    piv, d = [], []
    for _ in range(min(R.shape)):
        norms = np.linalg.norm(R[left], axis=1)
        k = int(np.argmax(norms))
        i = left.pop(k)
        piv.append(i)
        d.append(float(norms[k]))
        if norms[k] == 0 or not left:
            break
        q = R[i] / norms[k]
        for _ in range(2):
            R[left] -= np.outer(R[left] @ q, q)
    piv += left
    return np.array(piv, dtype=np.intp), np.array(d + [0.0] * (n - len(d)))


def svec_index(n: int):
    """(i, j, scale) in Clarabel's PSDTriangle order: upper triangle, column-major, sqrt2 off-diag."""
    out = []
    r2 = math.sqrt(2.0)
    for j in range(n):
        for i in range(j + 1):
            out.append((i, j, 1.0 if i == j else r2))
    return out


# ---- on-disk cache of compiled block models (per machine; safe to delete) -------------
def _source_digest() -> str:
    """Digest of the code a cached block model comes from: this module, the ellipsoid SDP and its
    block builder (read as files: no import, so no cycle)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in (Path(__file__), here / "families" / "ellipsoid" / "sdp.py", here / "families" / "_blocks.py"):
        try:
            h.update(f.read_bytes())
        except OSError:
            h.update(str(f).encode())
    return h.hexdigest()


_SOURCE_DIGEST = _source_digest()


def _cache_load(key: str, names: tuple):
    d = cache_dir()
    if d is None:
        return None
    f = d / f"conic-{key}.npz"
    try:
        with np.load(f, allow_pickle=False) as z:
            out = []
            for part in ("C0", "Cm", "G0", "Gm"):
                out.append({n: z[f"{part}:{n}"] for n in names})
            return tuple(out)
    except (OSError, KeyError, ValueError, EOFError):
        return None


def _cache_save(key: str, parts, names: tuple) -> None:
    d = cache_dir()
    if d is None:
        return
    try:
        d.mkdir(parents=True, exist_ok=True)
        arrays = {f"{name}:{n}": part[n] for name, part in zip(("C0", "Cm", "G0", "Gm"), parts)
                  for n in names}
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write(d / f"conic-{key}.npz", buf.getvalue(), fsync=False)   # concurrent workers are fine
    except (OSError, BadInputError):
        pass                                        # a cache that cannot be written is no cache


# ---- the shared machinery: bilinear block models, svec rows, one Clarabel call ----------
def extract_bilinear(eval_fn, names: tuple, n_theta: int, nv: int) -> tuple:
    """Coefficient tensors of blocks bilinear in (theta, v), from the block builder itself.

    ``eval_fn(theta, v)`` -> {name: float matrix}.  Returns (C0, Cm, G0, Gm), dicts by block
    name, with ``block = C0 + sum_m theta_m Cm[m] + sum_i v_i (G0[i] + sum_m theta_m Gm[m, i])``.
    Raises AssertionError if the model does not reproduce the builder at a random point.
    """
    z_t, z_v = np.zeros(n_theta), np.zeros(nv)
    f00 = eval_fn(z_t, z_v)
    fm0 = [eval_fn(np.eye(n_theta)[m], z_v) for m in range(n_theta)]
    f0i = [eval_fn(z_t, np.eye(nv)[i]) for i in range(nv)]
    fmi = [[eval_fn(np.eye(n_theta)[m], np.eye(nv)[i]) for i in range(nv)] for m in range(n_theta)]
    C0, Cm, G0, Gm = {}, {}, {}, {}
    for n in names:
        C0[n] = f00[n]
        Cm[n] = np.stack([fm0[m][n] - f00[n] for m in range(n_theta)])
        G0[n] = np.stack([f0i[i][n] - f00[n] for i in range(nv)])
        gm = np.zeros((n_theta, nv) + f00[n].shape)
        for m in range(n_theta):
            for i in range(nv):
                gm[m, i] = fmi[m][i][n] - fm0[m][n] - G0[n][i]
        Gm[n] = gm
    parts = (C0, Cm, G0, Gm)
    if not bilinear_consistent(eval_fn, parts, names, n_theta, nv):
        raise AssertionError("a block is not bilinear in (theta, v)")
    return parts


def bilinear_coeffs(parts, n, theta) -> tuple:
    """(C, G) with block ``n`` = C + sum_i v_i G[i] at theta."""
    C0, Cm, G0, Gm = parts
    C = C0[n] + np.tensordot(theta, Cm[n], axes=1)
    G = G0[n] + np.tensordot(theta, Gm[n], axes=1)
    return C, G


def bilinear_consistent(eval_fn, parts, names: tuple, n_theta: int, nv: int) -> bool:
    """The model reproduces the builder at a (fixed-seed) random point."""
    rng = np.random.default_rng(12345)
    th, v = rng.normal(size=n_theta), rng.normal(size=nv)
    ref = eval_fn(th, v)
    try:
        for n in names:
            C, G = bilinear_coeffs(parts, n, th)
            if not np.allclose(C + np.tensordot(v, G, axes=1), ref[n], rtol=1e-9, atol=1e-9):
                return False
        return True
    except (KeyError, ValueError, TypeError):
        return False


def compile_bilinear(eval_fn, names: tuple, n_theta: int, nv: int, key: str) -> tuple:
    """:func:`extract_bilinear`, through the on-disk cache (a cached model is used only if it
    reproduces the builder at a random point; otherwise it is recompiled and rewritten)."""
    cached = _cache_load(key, names)
    if cached is not None and bilinear_consistent(eval_fn, cached, names, n_theta, nv):
        return cached
    parts = extract_bilinear(eval_fn, names, n_theta, nv)
    _cache_save(key, parts, names)
    return parts


def model_key(*items) -> str:
    """Cache key of a compiled model: the source digest and everything the model depends on."""
    h = hashlib.sha256(_SOURCE_DIGEST.encode())
    h.update(repr((*items, np.__version__)).encode())
    return h.hexdigest()[:32]


def stack_fixed(A_rows: list, b_rows: list, fixed: int, val: float) -> tuple:
    """``(A, b, col)``: the stacked rows with the fixed variable (level t, or margin lam) set to
    ``val`` (moved into b) and its column ``col`` dropped from A."""
    A = np.vstack(A_rows)
    col = A[:, fixed].copy()
    return np.delete(A, fixed, axis=1), np.concatenate(b_rows) - col * val, col


class SvecRows:
    """Row map of one PSD cone ``-M[keep, keep] (scaled)`` in Clarabel's PSDTriangle order.

    Precomputed once: the (i, j) index arrays and sqrt2 scales, so a solve forms the rows by
    numpy fancy indexing instead of a Python loop."""

    def __init__(self, keep: tuple):
        idx = svec_index(len(keep))
        self.m = len(keep)
        self.gi = np.array([keep[i] for i, _, _ in idx], dtype=np.intp)
        self.gj = np.array([keep[j] for _, j, _ in idx], dtype=np.intp)
        self.sc = np.array([sc for _, _, sc in idx])
        self.diag = np.array([r for r, (i, j, _) in enumerate(idx) if i == j], dtype=np.intp)

    def neg_block(self, C, G, dscale=None) -> tuple:
        """(A, b) with s = b - A v = svec(-(C + sum_i v_i G_i)) restricted to ``keep``."""
        sc = self.sc if dscale is None else self.sc * np.asarray(dscale)[self.gi] * np.asarray(dscale)[self.gj]
        A = G[:, self.gi, self.gj].T * sc[:, None]
        b = -sc * C[self.gi, self.gj]
        return A, b


class _CSC:
    """The three arrays of a CSC matrix, in the form Clarabel's Python binding reads.

    (Duck-typed so the solve path does not import scipy.sparse; see :func:`clarabel_solve`.)"""

    has_canonical_format = True
    has_sorted_indices = True

    def __init__(self, shape, data, indices, indptr):
        self.shape = shape
        self.data = np.ascontiguousarray(data, dtype=float)
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.nnz = len(self.data)

    @classmethod
    def from_dense(cls, A: np.ndarray) -> _CSC:
        At = A.T
        mask = At != 0
        rows = np.nonzero(mask)[1]
        indptr = np.concatenate(([0], np.cumsum(mask.sum(axis=1))))
        return cls(A.shape, At[mask], rows, indptr)

    @classmethod
    def zeros(cls, n: int) -> _CSC:
        return cls((n, n), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(n + 1, dtype=np.int64))

    def to_scipy(self):
        import scipy.sparse as sps
        return sps.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)


_SETTINGS_CACHE: dict = {}


def clarabel_settings(options: dict):
    """A Clarabel settings object with ``options`` applied (one object per distinct option set)."""
    import clarabel
    key = tuple(sorted(options.items()))
    st = _SETTINGS_CACHE.get(key)
    if st is None:
        st = clarabel.DefaultSettings()
        for k, val in options.items():
            setattr(st, k, val)
        _SETTINGS_CACHE[key] = st
    return st


def clarabel_solve(q, A, b, cones, options: dict | None = None):
    """One Clarabel solve of  min q'x  s.t.  b - A x in cones  (A dense or :class:`_CSC`, P = 0).

    Returns ``(solution or None, status string, seconds)``; never raises on a solver failure.
    The status string is Clarabel's (``Solved``, ``PrimalInfeasible``, ``MaxIterations`` ...)
    or ``error: <message>``."""
    import clarabel

    from gainsynth._lapack import preload
    preload()                                   # Clarabel's LAPACK without all of scipy.linalg (~0.3 s)
    st = clarabel_settings(dict(CLARABEL_COMPILED, **(options or {})))     # the policy: gainsynth.solve
    n = A.shape[1]
    Asp = A if isinstance(A, _CSC) else _CSC.from_dense(A)
    P0 = _CSC.zeros(n)
    t0 = time.perf_counter()
    try:
        try:
            solver = clarabel.DefaultSolver(P0, q, Asp, b, cones, st)
        except (AttributeError, TypeError):     # a binding that wants scipy's own type
            solver = clarabel.DefaultSolver(P0.to_scipy(), q, Asp.to_scipy(), b, cones, st)
        sol = solver.solve()
    except Exception as exc:  # pragma: no cover - solver glue failure
        return None, f"error: {exc}", time.perf_counter() - t0
    return sol, str(sol.status), time.perf_counter() - t0
