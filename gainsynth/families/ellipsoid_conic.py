"""The ellipsoid SDP in Clarabel's conic form, compiled once per process (no CVXPY per solve).

The SDP (normalised units k1 = L = 1, solver-scaled coordinates, see ``theory.md (Part II)`` §3):

    variables v = (Pt[6], c[nb], tau[4], lam, t)
    every block (reduced to its kept rows)  <=  -lam I        (PSD cones)
    Pt (reduced)                            >=   lam I
    [[t, e_w^T], [e_w, Pt]]                 >=   0            ((Pt^-1)_ww <= t, Schur)
    tau >= 0, |c| <= C_MAX, trace Pt <= C_MAX, lam <= 1
    structural equalities of the form (zero rows of the unweighted blocks, P pattern)

Two objectives share the compiled data: ``max lam`` at a fixed level ``t`` (the robust,
bisection-friendly form) and ``min t`` at a fixed margin ``lam`` (one solve per alpha).

Every block entry is bilinear in (theta, v) with theta = (kappa2, kappa3, kappa4, alpha1,
alpha2).  The coefficient tensors are extracted once by evaluating the *same* block builder
(:func:`ellipsoid_core.ellipsoid_blocks`) at unit vectors, and checked at a random point, so
the conic data is the builder's algebra, not a second hand-written copy.  Per solve only
``A(theta) = A0 + sum theta_m A_m`` is formed (numpy) and handed to Clarabel.

This module never certifies anything: its output is a float candidate that
``ellipsoid.verify_exact_data`` re-checks (float eigenvalues + exact LDL^T).
"""
from __future__ import annotations

import hashlib
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gainsynth._io import atomic_write
from gainsynth._paths import cache_dir
from gainsynth.errors import BadInputError
from gainsynth.families.ellipsoid_core import (X_EXPS_ELLIPSOID, combine, ellipsoid_blocks,
                                              multiplier_basis)

#: Bounds that keep the SDP compact (same as the former CVXPY model).
C_MAX = 1e4
#: Clarabel options (tight; only status Solved is ever used).  Tuned for these small dense
#: SDPs (PSD cones of order <= 7): chordal decomposition finds nothing to split and only adds
#: set-up, and iterative refinement of the KKT solves costs ~25 % of the time for no change of
#: the iteration count.  Tolerances stay tight: loosening them changes the alpha-search path.
#: On the 36-point bench grid: identical verdicts, bounds within the search's own resolution
#: (see benchmarks/bench_sweep.py), ~1.9x less time in Clarabel.  Never a soundness matter:
#: every candidate is re-checked exactly.
CLARABEL_OPTIONS = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9,
                    "max_iter": 200, "verbose": False,
                    "chordal_decomposition_enable": False, "iterative_refinement_enable": False}
N_THETA = 5
#: names of the blocks in the order they appear as PSD cones
BLOCKS = ("weighted", "unweighted", "perp_weighted", "perp_unweighted")
#: forms whose conic data is affine in theta (no equality rows): solved on the fast path
AFFINE_FORMS = ("3-state",)
#: index pairs of the upper triangle of Pt in the variable vector
P_IDX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class Form:
    """Which certificate structure the SDP encodes.

    ``name``: "3-state" (alpha2 >= 0 free, no structural zeros) or "energy"
    (alpha2 = 0, p23 = 0, p22 = kappa4 p33; with kappa4 = 0 this is the 2-state
    Moreno-Osorio form with zero s^2 row/column of P).
    ``zero``: block name -> indices of rows that must vanish identically.
    ``p_zero``: indices of P's rows that are zero (2-state: (1,)).
    """

    name: str
    zero: tuple = ()          # ((block, (i, ...)), ...)
    p_zero: tuple = ()

    def zero_rows(self, block: str) -> tuple:
        return dict(self.zero).get(block, ())

    @property
    def key(self):
        return (self.name, self.zero, self.p_zero)


def form_for(kind: str, kappa2_zero: bool, kappa4_zero: bool) -> Form:
    """The structure of ``kind`` for the gain pattern (which of kappa2, kappa4 vanish).

    Derivation: ``theory.md (Part II)`` §2b.  Indices of x = (1, s, s^2, a, b, s b).

    * "3-state": nothing forced (needs kappa2 > 0; alpha2 > 0 when kappa4 = 0).
    * "energy" (kappa4 > 0): alpha2 = 0, p23 = 0, p22 = kappa4 p33.  The unweighted a-row
      vanishes identically (its diagonal 2 p23 + alpha2 p33 is 0 and no multiplier reaches
      it), and so does the s^2 row when kappa2 = 0 (diagonal -2 kappa2 p22 = 0).
    * "2-state" (kappa2 = kappa4 = 0): p12 = p22 = p23 = 0, alpha2 = 0; the unweighted part
      is identically zero, hence so is the weighted s^2 row (its s^4 diagonal could only be
      fed by an unweighted s^3 term).
    """
    if kind == "3-state":
        return Form("3-state")
    if kind == "energy":
        if kappa4_zero:
            raise ValueError("the energy form needs kappa4 > 0 (use 2-state or 3-state)")
        zu = (2, 3) if kappa2_zero else (3,)
        return Form("energy", (("unweighted", zu), ("perp_unweighted", (0,))), ())
    if kind == "2-state":
        if not (kappa2_zero and kappa4_zero):
            raise ValueError("the 2-state form needs kappa2 = kappa4 = 0")
        return Form("2-state", (("weighted", (2,)), ("unweighted", (0, 1, 2, 3, 4, 5)),
                                ("perp_unweighted", (0, 1))), (1,))
    raise ValueError(kind)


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
    from gainsynth.families import ellipsoid_core
    h = hashlib.sha256()
    for f in (__file__, ellipsoid_core.__file__):
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            h.update(f.encode())
    return h.hexdigest()


_SOURCE_DIGEST = _source_digest()


def _cache_load(key: str, names: tuple = BLOCKS):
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


def _cache_save(key: str, parts, names: tuple = BLOCKS) -> None:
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
    st = clarabel_settings(dict(CLARABEL_OPTIONS, **(options or {})))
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


class ConicEllipsoidSDP:
    """Compiled conic data for one (d2 scaling, structural form, Z/S level index)."""

    def __init__(self, dz: tuple, form: Form, which: int = 2):
        self.basis = multiplier_basis(X_EXPS_ELLIPSOID)
        self.nb = len(self.basis)
        self.dz = tuple(float(x) for x in dz)
        self.form = form
        self.which = which
        nb = self.nb
        self.i_P = 0
        self.i_c = 6
        self.i_tau = 6 + nb
        self.i_lam = 10 + nb
        self.i_t = 11 + nb
        self.nv = 12 + nb
        self._compile()
        self.n_solves = 0
        self.solver_seconds = 0.0

    # ------------------------------------------------------------------ building blocks
    def _eval(self, theta, v) -> dict:
        k2, k3, k4, a1, a2 = theta
        dz = self.dz
        Pt = np.zeros((3, 3))
        for q, (i, j) in enumerate(P_IDX):
            Pt[i, j] = Pt[j, i] = v[self.i_P + q]
        P = [[Pt[i, j] / (dz[i] * dz[j]) for j in range(3)] for i in range(3)]
        c = list(v[self.i_c:self.i_c + self.nb])
        N1, N2 = combine(self.basis, c, 0), combine(self.basis, c, 1)
        tau = list(v[self.i_tau:self.i_tau + 4])
        D = (1.0, dz[0], dz[1], 1.0, 1.0, dz[0])
        bl = ellipsoid_blocks((1.0, k2, k3, k4), 1.0, a1, a2, P, tau, N1, N2, scale=D)
        return {n: np.array(bl[n][0], dtype=float) for n in BLOCKS}

    def _compile(self):
        """Coefficients of the bilinear block model; loaded from the on-disk cache when valid.

        A cached model is used only if it reproduces a direct evaluation at a random point
        (the same check a fresh compile must pass), so a stale or corrupt cache file is
        recompiled, never trusted.  Certificates are re-checked independently anyway.
        """
        parts = compile_bilinear(self._eval, BLOCKS, N_THETA, self.nv, self._cache_key())
        self.C0, self.Cm, self.G0, self.Gm = parts
        self._layout()

    def _cache_key(self) -> str:
        return model_key(self.dz, self.form, self.which, N_THETA, self.nv)

    def _model_consistent(self) -> bool:
        return bilinear_consistent(self._eval, (self.C0, self.Cm, self.G0, self.Gm), BLOCKS, N_THETA, self.nv)

    def _compile_fresh(self):
        self.C0, self.Cm, self.G0, self.Gm = extract_bilinear(self._eval, BLOCKS, N_THETA, self.nv)
        self._layout()

    def _block_coeffs(self, n, theta):
        """(C, G) with block = C + sum_i v_i G[i] at theta."""
        return bilinear_coeffs((self.C0, self.Cm, self.G0, self.Gm), n, theta)

    def _block_model(self, n, theta, v):
        C, G = self._block_coeffs(n, theta)
        return C + np.tensordot(v, G, axes=1)

    # ------------------------------------------------------------------ cone layout
    def _layout(self):
        """Row structure of (A, b) as functions of theta: lists of (kind, data)."""
        f = self.form
        nv = self.nv
        # equality rows: zero rows of blocks (entries (i, j) with i in Z, all j, once each)
        self.eq_entries = []
        for n in BLOCKS:
            Zr = f.zero_rows(n)
            m = self.C0[n].shape[0]
            seen = set()
            for i in Zr:
                for j in range(m):
                    key = (min(i, j), max(i, j))
                    if key not in seen:
                        seen.add(key)
                        self.eq_entries.append((n, key))
        self.keep = {n: tuple(i for i in range(self.C0[n].shape[0]) if i not in f.zero_rows(n))
                     for n in BLOCKS}
        self.p_keep = tuple(i for i in range(3) if i not in f.p_zero)
        self.lin_rows = []  # fixed (theta-independent) linear inequalities: (a_row, b)

        def row(pairs, b):
            a = np.zeros(nv)
            for i, val in pairs:
                a[i] = val
            return a, b
        # tau >= 0  <=>  -tau <= 0  (s = b - a.v >= 0 with a = -e, b = 0)
        for q in range(4):
            self.lin_rows.append(row([(self.i_tau + q, -1.0)], 0.0))
        for q in range(self.nb):
            self.lin_rows.append(row([(self.i_c + q, 1.0)], C_MAX))
            self.lin_rows.append(row([(self.i_c + q, -1.0)], C_MAX))
        self.lin_rows.append(row([(self.i_P + 0, 1.0), (self.i_P + 3, 1.0), (self.i_P + 5, 1.0)], C_MAX))
        self.lin_rows.append(row([(self.i_lam, 1.0)], 1.0))
        self.A_lin = np.array([r[0] for r in self.lin_rows])
        self.b_lin = np.array([r[1] for r in self.lin_rows])
        self.svec = {n: SvecRows(self.keep[n]) for n in BLOCKS if self.keep[n]}
        self._fixed_rows = self._fixed_psd_rows()

    def _fixed_psd_rows(self) -> tuple:
        """theta-independent rows: Pt (reduced) - lam I >= 0 and the Schur block of the level."""
        nv = self.nv
        pk = self.p_keep
        idx = svec_index(len(pk))
        # Pt (reduced) - lam I >= 0:  s = Pt - lam I = b - A v with A = -svec(E) + lam
        Ap = np.zeros((len(idx), nv))
        bp = np.zeros(len(idx))
        p_diag = []
        for r, (ii, jj, sc) in enumerate(idx):
            Ap[r, self._p_var(pk[ii], pk[jj])] = -sc
            if ii == jj:
                p_diag.append(r)
        # Schur: [[t, e^T], [e, Pt_red]] >= 0
        w = pk.index(self.which)
        m = len(pk) + 1
        idx = svec_index(m)
        As = np.zeros((len(idx), nv))
        bs = np.zeros(len(idx))
        for r, (ii, jj, sc) in enumerate(idx):
            if ii == 0 and jj == 0:
                As[r, self.i_t] = -1.0
            elif ii == 0:
                bs[r] = sc * (1.0 if jj - 1 == w else 0.0)
            else:
                As[r, self._p_var(pk[ii - 1], pk[jj - 1])] = -sc
        return Ap, bp, np.array(p_diag, dtype=np.intp), As, bs, m

    def equality_rows(self, theta, coeffs=None):
        """(A_eq, b_eq) with A_eq v = b_eq: structural zeros of the form at theta."""
        rows, rhs = [], []
        coeffs = coeffs if coeffs is not None else {n: self._block_coeffs(n, theta) for n in BLOCKS}
        for n, (i, j) in self.eq_entries:
            C, G = coeffs[n]
            rows.append(G[:, i, j])
            rhs.append(-C[i, j])
        k4 = theta[2]
        if self.form.name in ("energy", "2-state"):
            dz = self.dz
            a = np.zeros(self.nv)
            a[self.i_P + 4] = 1.0  # p23 = 0
            rows.append(a)
            rhs.append(0.0)
            # p22 = kappa4 p33 in normalised units: Pt22/dz2^2 = kappa4 Pt33/dz3^2
            a = np.zeros(self.nv)
            a[self.i_P + 3] = 1.0
            a[self.i_P + 5] = -k4 * dz[1] ** 2 / dz[2] ** 2
            rows.append(a)
            rhs.append(0.0)
            if 1 in self.form.p_zero:
                a = np.zeros(self.nv)
                a[self.i_P + 1] = 1.0  # p12 = 0 (2-state)
                rows.append(a)
                rhs.append(0.0)
        A = np.array(rows).reshape(-1, self.nv)
        b = np.array(rhs)
        return independent_rows(A, b)

    def assemble(self, theta, *, lam_fixed=None, level=None, weights=None, bscale=None):
        """Clarabel data (P=0, q, A, b, cones) at theta, one objective mode."""
        return self._assemble(theta, lam_fixed, level, weights, bscale)[:6]

    def _assemble(self, theta, lam_fixed, level, weights, bscale):
        """:meth:`assemble` plus the fixed variable's column of A (its value moved into b)."""
        import clarabel
        A_rows, b_rows, cones = [], [], []
        coeffs = {n: self._block_coeffs(n, theta) for n in BLOCKS}
        if self.eq_entries or self.form.name in ("energy", "2-state"):
            Aeq, beq = self.equality_rows(theta, coeffs)
            if Aeq.shape[0]:
                A_rows.append(Aeq)
                b_rows.append(beq)
                cones.append(clarabel.ZeroConeT(Aeq.shape[0]))
        A_rows.append(self.A_lin)
        b_rows.append(self.b_lin)
        cones.append(clarabel.NonnegativeConeT(self.A_lin.shape[0]))
        # alpha2 = 0 is a parameter of the energy form, nothing to add here
        wts = weights or {}
        for n in BLOCKS:
            sv = self.svec.get(n)
            if sv is None:
                continue
            C, G = coeffs[n]
            # s = -M_keep - lam I = b - A v:  b = -svec(C), A = svec(G) (+ e_ii for lam)
            Ab, bb = sv.neg_block(C, G, (bscale or {}).get(n))
            Ab[sv.diag, self.i_lam] += wts.get(n, 1.0)
            A_rows.append(Ab)
            b_rows.append(bb)
            cones.append(clarabel.PSDTriangleConeT(sv.m))
        Ap, bp, p_diag, As, bs, m = self._fixed_rows
        Ap = Ap.copy()
        Ap[p_diag, self.i_lam] = wts.get("P", 1.0)
        A_rows.append(Ap)
        b_rows.append(bp)
        cones.append(clarabel.PSDTriangleConeT(len(self.p_keep)))
        A_rows.append(As)
        b_rows.append(bs)
        cones.append(clarabel.PSDTriangleConeT(m))
        A = np.vstack(A_rows)
        b = np.concatenate(b_rows)
        # substitute the fixed variable (level t, or margin lam) and drop its column
        q, fixed, val = self._objective(lam_fixed, level)
        col = A[:, fixed].copy()
        b = b - col * val
        A = np.delete(A, fixed, axis=1)
        return q, A, b, cones, fixed, val, col

    def _objective(self, lam_fixed, level) -> tuple:
        """(q without the fixed column, fixed index, its value): ``max lam`` at a fixed level t,
        or ``min t`` at a fixed margin lam."""
        q = np.zeros(self.nv)
        if lam_fixed is None:
            q[self.i_lam] = -1.0
            fixed, val = self.i_t, float(level)
        else:
            q[self.i_t] = 1.0
            fixed, val = self.i_lam, float(lam_fixed)
        return np.delete(q, fixed), fixed, val

    def _p_var(self, i, j):
        i, j = min(i, j), max(i, j)
        return self.i_P + P_IDX.index((i, j))

    # ------------------------------------------------------------------ solve
    # ------------------------------------------------------------------ affine fast path
    def _affine_rows(self) -> tuple:
        """(A_stack, b_stack, cones): the full rows (no equality rows, unit weights, no bscale)
        as A(theta) = A_stack[0] + sum_m theta_m A_stack[1 + m] (likewise b), built from the
        same coefficient tensors and row maps as :meth:`assemble`."""
        import clarabel
        nt, nv = N_THETA, self.nv
        As, bs, cones = [], [], []

        def const(A, b):
            St = np.zeros((1 + nt,) + A.shape)
            St[0] = A
            Sb = np.zeros((1 + nt, len(b)))
            Sb[0] = b
            As.append(St)
            bs.append(Sb)
        const(self.A_lin, self.b_lin)
        cones.append(clarabel.NonnegativeConeT(self.A_lin.shape[0]))
        for n in BLOCKS:
            sv = self.svec.get(n)
            if sv is None:
                continue
            St = np.zeros((1 + nt, len(sv.sc), nv))
            Sb = np.zeros((1 + nt, len(sv.sc)))
            St[0], Sb[0] = sv.neg_block(self.C0[n], self.G0[n])
            St[0][sv.diag, self.i_lam] += 1.0
            for m in range(nt):
                St[1 + m], Sb[1 + m] = sv.neg_block(self.Cm[n][m], self.Gm[n][m])
            As.append(St)
            bs.append(Sb)
            cones.append(clarabel.PSDTriangleConeT(sv.m))
        Ap, bp, p_diag, Asch, bsch, m = self._fixed_rows
        Ap = Ap.copy()
        Ap[p_diag, self.i_lam] = 1.0
        const(Ap, bp)
        cones.append(clarabel.PSDTriangleConeT(len(self.p_keep)))
        const(Asch, bsch)
        cones.append(clarabel.PSDTriangleConeT(m))
        return np.concatenate(As, axis=1), np.concatenate(bs, axis=1), cones

    def _affine_mode(self, fixed: int) -> tuple:
        """Per objective mode (the fixed variable's column removed): the CSC pattern of A(theta)
        over all theta and the stacked nonzero values, so a solve is two small mat-vecs."""
        key = ("affine", fixed)
        got = self.__dict__.get("_affine_cache", {}).get(key)
        if got is not None:
            return got
        A_stack, b_stack, cones = self._affine_rows()
        col = A_stack[:, :, fixed].copy()
        Ared = np.delete(A_stack, fixed, axis=2)
        At = Ared.transpose(0, 2, 1)                               # column-major order
        mask = np.any(At != 0, axis=0)
        rows = np.nonzero(mask)[1]
        indptr = np.concatenate(([0], np.cumsum(mask.sum(axis=1))))
        data_stack = At[:, mask]
        got = (data_stack, rows, indptr, Ared.shape[1:], b_stack, col, cones)
        self.__dict__.setdefault("_affine_cache", {})[key] = got
        return got

    def _fast_data(self, theta, fixed, val, with_column=False) -> tuple:
        data_stack, rows, indptr, shape, b_stack, col, cones = self._affine_mode(fixed)
        th = np.concatenate(([1.0], theta))
        A = _CSC(shape, th @ data_stack, rows, indptr)
        colv = th @ col
        b = th @ b_stack - colv * val
        return (A, b, cones, colv) if with_column else (A, b, cones)

    def solve(self, theta, *, lam_fixed=None, level=None, options=None, weights=None, bscale=None):
        """Solve at theta.  Returns (status_str, values dict or None, lam, t)."""
        theta = np.asarray(theta, float)
        # Only the form known to have no equality rows: a form added later (with rows of its
        # own in equality_rows) takes the general path until it is listed here.
        fast = (weights is None and bscale is None and not self.eq_entries
                and self.form.name in AFFINE_FORMS)
        if fast:
            q, fixed, val = self._objective(lam_fixed, level)
            A, b, cones, col = self._fast_data(theta, fixed, val, with_column=True)
        else:
            q, A, b, cones, fixed, val, col = self._assemble(theta, lam_fixed, level, weights, bscale)
        sol, status, dt = clarabel_solve(q, A, b, cones, options)
        self.n_solves += 1
        if sol is None:
            return status, None, None, None
        self.solver_seconds += dt
        if status != "Solved":
            return status, None, None, None
        x = np.insert(np.array(sol.x), fixed, val)
        if not np.all(np.isfinite(x)):
            return "NonFinite", None, None, None
        Pt = np.zeros((3, 3))
        for qq, (i, j) in enumerate(P_IDX):
            Pt[i, j] = Pt[j, i] = x[self.i_P + qq]
        vals = {"Pt": Pt, "c": x[self.i_c:self.i_c + self.nb].copy(),
                "tau": x[self.i_tau:self.i_tau + 4].copy(), "lam": float(x[self.i_lam]),
                "t": float(x[self.i_t])}
        vals["x"] = x
        if lam_fixed is None:
            z = np.asarray(sol.z)
            # sensitivity of the max margin to the level (b = b0 - col t, d(-lam)/db = -z), a
            # supergradient of the concave lam*(t): the search's Newton steps on the level
            vals["dlam_dt"] = -float(np.dot(z, col))
            if fast:
                vals["dual"] = (fixed, val, z)          # for dlam_dtheta (on demand)
        return status, vals, vals["lam"], vals["t"]

    def dlam_dtheta(self, vals: dict, m: int) -> float | None:
        """d lam*/d theta_m at a max-margin solution of the affine path (None otherwise): with
        A(theta) v + s = b(theta), the envelope theorem gives d(-lam) = z'(dA v - db)."""
        if "dual" not in vals:
            return None
        fixed, val, z = vals["dual"]
        data_stack, rows, indptr, shape, b_stack, col, _ = self._affine_mode(fixed)
        v = np.delete(vals["x"], fixed)
        Av = np.zeros(shape[0])
        counts = np.diff(indptr)
        np.add.at(Av, rows, data_stack[1 + m] * np.repeat(v, counts))   # CSC: column j holds v_j's entries
        db = b_stack[1 + m] - col[1 + m] * val
        return -(float(z @ Av) - float(z @ db))

    def block_values(self, theta, x) -> dict:
        """Float blocks (unscaled by bscale) at a solution vector x."""
        return {n: self._block_model(n, np.asarray(theta, float), x) for n in BLOCKS}

    def suggest_scale(self, theta, x, floor=1e-12) -> dict:
        """Per-block diagonal congruence making the kept diagonals ~ -1 (powers of two)."""
        out = {}
        for n, M in self.block_values(theta, x).items():
            d = np.abs(np.diag(M))
            d = np.maximum(d, floor * max(1e-300, d.max()))
            out[n] = tuple(float(2.0 ** round(-0.5 * math.log2(v))) for v in d)
        return out
