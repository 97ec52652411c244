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
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sps

from gainsynth._paths import cache_dir

from gainsynth.families.ellipsoid_core import (X_EXPS_ELLIPSOID, combine, ellipsoid_blocks,
                                              multiplier_basis)

#: Bounds that keep the SDP compact (same as the former CVXPY model).
C_MAX = 1e4
#: Clarabel options (tight; only status Solved is ever used).
CLARABEL_OPTIONS = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9,
                    "max_iter": 200, "verbose": False}
N_THETA = 5
#: names of the blocks in the order they appear as PSD cones
BLOCKS = ("weighted", "unweighted", "perp_weighted", "perp_unweighted")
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
    import scipy.linalg as sla
    _, R, piv = sla.qr(A.T, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > tol * max(1.0, d[0])))
    sel = np.sort(piv[:rank])
    return A[sel], b[sel]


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


def _cache_load(key: str):
    d = cache_dir()
    if d is None:
        return None
    f = d / f"conic-{key}.npz"
    try:
        with np.load(f, allow_pickle=False) as z:
            out = []
            for part in ("C0", "Cm", "G0", "Gm"):
                out.append({n: z[f"{part}:{n}"] for n in BLOCKS})
            return tuple(out)
    except (OSError, KeyError, ValueError, EOFError):
        return None


def _cache_save(key: str, parts) -> None:
    d = cache_dir()
    if d is None:
        return
    try:
        d.mkdir(parents=True, exist_ok=True)
        arrays = {f"{name}:{n}": part[n] for name, part in zip(("C0", "Cm", "G0", "Gm"), parts)
                  for n in BLOCKS}
        tmp = d / f".conic-{key}.{os.getpid()}.tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, d / f"conic-{key}.npz")     # atomic: concurrent workers are fine
    except OSError:
        pass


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
        cached = _cache_load(self._cache_key())
        if cached is not None:
            self.C0, self.Cm, self.G0, self.Gm = cached
            if self._model_consistent():
                self._layout()
                return
        self._compile_fresh()
        _cache_save(self._cache_key(), (self.C0, self.Cm, self.G0, self.Gm))

    def _cache_key(self) -> str:
        h = hashlib.sha256(_SOURCE_DIGEST.encode())
        h.update(repr((self.dz, self.form, self.which, N_THETA, self.nv, np.__version__)).encode())
        return h.hexdigest()[:32]

    def _model_consistent(self) -> bool:
        rng = np.random.default_rng(12345)
        th, v = rng.normal(size=N_THETA), rng.normal(size=self.nv)
        ref = self._eval(th, v)
        try:
            return all(np.allclose(self._block_model(n, th, v), ref[n], rtol=1e-9, atol=1e-9)
                       for n in BLOCKS)
        except (KeyError, ValueError, TypeError):
            return False

    def _compile_fresh(self):
        nv, nt = self.nv, N_THETA
        z_t, z_v = np.zeros(nt), np.zeros(nv)
        f00 = self._eval(z_t, z_v)
        fm0 = [self._eval(np.eye(nt)[m], z_v) for m in range(nt)]
        f0i = [self._eval(z_t, np.eye(nv)[i]) for i in range(nv)]
        # bilinear part: only theta_m * v_i with both non-trivially present
        C0, Cm, G0, Gm = {}, {}, {}, {}
        for n in BLOCKS:
            C0[n] = f00[n]
            Cm[n] = np.stack([fm0[m][n] - f00[n] for m in range(nt)])
            G0[n] = np.stack([f0i[i][n] - f00[n] for i in range(nv)])
            gm = np.zeros((nt, nv) + f00[n].shape)
            for m in range(nt):
                th = np.eye(nt)[m]
                for i in range(nv):
                    gm[m, i] = self._eval(th, np.eye(nv)[i])[n] - fm0[m][n] - G0[n][i]
            Gm[n] = gm
        self.C0, self.Cm, self.G0, self.Gm = C0, Cm, G0, Gm
        # consistency check of the bilinear model at a random point
        if not self._model_consistent():
            raise AssertionError("a block is not bilinear in (theta, v)")
        self._layout()

    def _block_coeffs(self, n, theta):
        """(C, G) with block = C + sum_i v_i G[i] at theta."""
        C = self.C0[n] + np.tensordot(theta, self.Cm[n], axes=1)
        G = self.G0[n] + np.tensordot(theta, self.Gm[n], axes=1)
        return C, G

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
            a = np.zeros(self.nv); a[self.i_P + 4] = 1.0           # p23 = 0
            rows.append(a); rhs.append(0.0)
            # p22 = kappa4 p33 in normalised units: Pt22/dz2^2 = kappa4 Pt33/dz3^2
            a = np.zeros(self.nv); a[self.i_P + 3] = 1.0; a[self.i_P + 5] = -k4 * dz[1] ** 2 / dz[2] ** 2
            rows.append(a); rhs.append(0.0)
            if 1 in self.form.p_zero:
                a = np.zeros(self.nv); a[self.i_P + 1] = 1.0        # p12 = 0 (2-state)
                rows.append(a); rhs.append(0.0)
        A = np.array(rows).reshape(-1, self.nv)
        b = np.array(rhs)
        return independent_rows(A, b)

    def assemble(self, theta, *, lam_fixed=None, level=None, weights=None, bscale=None):
        """Clarabel data (P=0, q, A, b, cones) at theta, one objective mode."""
        nv = self.nv
        A_rows, b_rows, cones = [], [], []
        import clarabel
        coeffs = {n: self._block_coeffs(n, theta) for n in BLOCKS}
        Aeq, beq = self.equality_rows(theta, coeffs)
        if Aeq.shape[0]:
            A_rows.append(Aeq); b_rows.append(beq); cones.append(clarabel.ZeroConeT(Aeq.shape[0]))
        A_rows.append(self.A_lin); b_rows.append(self.b_lin)
        cones.append(clarabel.NonnegativeConeT(self.A_lin.shape[0]))
        # alpha2 = 0 is a parameter of the energy form, nothing to add here
        wts = weights or {}
        for n in BLOCKS:
            keep = self.keep[n]
            if not keep:
                continue
            C, G = coeffs[n]
            m = len(keep)
            idx = svec_index(m)
            # s = -M_keep - lam I = b - A v:  b = -svec(C), A = svec(G) (+ e_ii for lam)
            Ab = np.zeros((len(idx), nv)); bb = np.zeros(len(idx))
            dsc = (bscale or {}).get(n)
            for r, (ii, jj, sc) in enumerate(idx):
                gi, gj = keep[ii], keep[jj]
                if dsc is not None:
                    sc = sc * dsc[gi] * dsc[gj]
                Ab[r, :] = sc * G[:, gi, gj]
                bb[r] = -sc * C[gi, gj]
                if ii == jj:
                    Ab[r, self.i_lam] += wts.get(n, 1.0)
            A_rows.append(Ab); b_rows.append(bb); cones.append(clarabel.PSDTriangleConeT(m))
        # Pt (reduced) - lam I >= 0:  s = Pt - lam I = b - A v with A = -svec(E) + lam
        pk = self.p_keep
        idx = svec_index(len(pk))
        Ab = np.zeros((len(idx), nv)); bb = np.zeros(len(idx))
        for r, (ii, jj, sc) in enumerate(idx):
            Ab[r, self._p_var(pk[ii], pk[jj])] = -sc
            if ii == jj:
                Ab[r, self.i_lam] = wts.get("P", 1.0)
        A_rows.append(Ab); b_rows.append(bb); cones.append(clarabel.PSDTriangleConeT(len(pk)))
        # Schur: [[t, e^T], [e, Pt_red]] >= 0
        w = pk.index(self.which)
        m = len(pk) + 1
        idx = svec_index(m)
        Ab = np.zeros((len(idx), nv)); bb = np.zeros(len(idx))
        for r, (ii, jj, sc) in enumerate(idx):
            if ii == 0 and jj == 0:
                Ab[r, self.i_t] = -1.0
            elif ii == 0:
                bb[r] = sc * (1.0 if jj - 1 == w else 0.0)
            else:
                Ab[r, self._p_var(pk[ii - 1], pk[jj - 1])] = -sc
        A_rows.append(Ab); b_rows.append(bb); cones.append(clarabel.PSDTriangleConeT(m))
        A = np.vstack(A_rows)
        b = np.concatenate(b_rows)
        q = np.zeros(nv)
        # substitute the fixed variable (level t, or margin lam) and drop its column
        if lam_fixed is None:
            q[self.i_lam] = -1.0
            fixed, val = self.i_t, float(level)
        else:
            q[self.i_t] = 1.0
            fixed, val = self.i_lam, float(lam_fixed)
        b = b - A[:, fixed] * val
        A = np.delete(A, fixed, axis=1)
        q = np.delete(q, fixed)
        return q, A, b, cones, fixed, val

    def _p_var(self, i, j):
        i, j = min(i, j), max(i, j)
        return self.i_P + P_IDX.index((i, j))

    # ------------------------------------------------------------------ solve
    def solve(self, theta, *, lam_fixed=None, level=None, options=None, weights=None, bscale=None):
        """Solve at theta.  Returns (status_str, values dict or None, lam, t)."""
        import clarabel
        q, A, b, cones, fixed, val = self.assemble(np.asarray(theta, float), lam_fixed=lam_fixed,
                                                   level=level, weights=weights, bscale=bscale)
        st = clarabel.DefaultSettings()
        for k, val in dict(CLARABEL_OPTIONS, **(options or {})).items():
            setattr(st, k, val)
        Pq = sps.csc_matrix((self.nv - 1, self.nv - 1))
        Asp = sps.csc_matrix(A)
        t0 = time.perf_counter()
        try:
            solver = clarabel.DefaultSolver(Pq, q, Asp, b, cones, st)
            sol = solver.solve()
        except Exception as exc:  # pragma: no cover - solver glue failure
            self.n_solves += 1
            return f"error: {exc}", None, None, None
        self.solver_seconds += time.perf_counter() - t0
        self.n_solves += 1
        status = str(sol.status)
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
        return status, vals, vals["lam"], vals["t"]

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
