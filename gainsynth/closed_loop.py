"""The closed loop (44) of the vector super-twisting controller: its one definition.

    S' = -k1 S/||S||^(1/2) - k2 S + Z + xi
    Z' = -k3 S/||S||        - k4 S

At S = 0 the discontinuous terms are taken as 0 (the value selected by the
Filippov set that keeps the state there when it can).

:func:`rhs3` is the formula, written on scalar components with NumPy functions only and
no branch, so the same source serves every caller: NumPy arrays of components (batched,
:func:`rhs`), and the compiled kernels of :mod:`gainsynth.simulation`, which compile it
with numba (``numba.extending.register_jitable``).  :func:`symbolic_rhs` is the SymPy
form used by the symbolic decomposition; it is an independent transcription, and the tests
compare the two.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from gainsynth.gains import Gains

__all__ = ["rhs3", "rhs", "symbols", "symbolic_rhs", "KERNEL_FUNCTIONS"]


def rhs3(k1, k2, k3, k4, s0, s1, s2, z0, z1, z2, x0, x1, x2):
    """Right-hand side of (44) on components: ``(dS0, dS1, dS2, dZ0, dZ1, dZ2)``.

    Parameters
    ----------
    k1, k2, k3, k4 : float
        Gains.
    s0, s1, s2, z0, z1, z2, x0, x1, x2 : float or ndarray
        Components of S, Z and xi (scalars, or arrays of one shape for a batch).

    Returns
    -------
    tuple of 6 floats or ndarrays
        The components of S' and Z'.  Finite at S = 0, where the discontinuous terms are 0.

    Notes
    -----
    With r = ||S||: S' = -(k1 r^(-1/2) + k2) S + Z + xi and Z' = -(k3/r + k4) S.  At r = 0 the
    coefficients are evaluated at r = 1 instead (``r + (r == 0)``) and multiply S = 0, so the
    terms are exactly zero without a branch (which keeps the function valid for arrays).
    """
    r = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    r_safe = r + (r == 0.0)
    g = k1 / np.sqrt(r_safe) + k2
    e = k3 / r_safe + k4
    return (-g * s0 + z0 + x0, -g * s1 + z1 + x1, -g * s2 + z2 + x2,
            -e * s0, -e * s1, -e * s2)


def rhs(S: np.ndarray, Z: np.ndarray, xi: np.ndarray, gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Right-hand side of (44), batched over leading axes (last axis has size 3).

    Parameters
    ----------
    S, Z, xi : array_like, shape (..., 3)
        States and disturbance (broadcast against each other).
    gains : Gains

    Returns
    -------
    dS, dZ : ndarray, shape (..., 3)
        S' and Z' from :func:`rhs3`; safe at S = 0 (no NaN).
    """
    S, Z, xi = np.broadcast_arrays(np.asarray(S, dtype=float), np.asarray(Z, dtype=float),
                                   np.asarray(xi, dtype=float))
    d = rhs3(*gains.as_tuple(), S[..., 0], S[..., 1], S[..., 2], Z[..., 0], Z[..., 1], Z[..., 2],
             xi[..., 0], xi[..., 1], xi[..., 2])
    return np.stack(d[:3], axis=-1), np.stack(d[3:], axis=-1)


def symbols() -> tuple[Any, Any, Any, tuple]:
    """SymPy symbols of the loop: S, Z, xi (3-vectors), gains k1..k4 (positive)."""
    import sympy as sp
    S = sp.Matrix(sp.symbols("s1:4", real=True))
    Z = sp.Matrix(sp.symbols("z1:4", real=True))
    xi = sp.Matrix(sp.symbols("xi1:4", real=True))
    k = sp.symbols("k1:5", positive=True)
    return S, Z, xi, k


def symbolic_rhs(S, Z, xi, k):
    """(44) as SymPy expressions (S != 0)."""
    import sympy as sp
    k1, k2, k3, k4 = k
    n = sp.sqrt((S.T * S)[0, 0])
    dS = -k1 * S / sp.sqrt(n) - k2 * S + Z + xi
    dZ = -k3 * S / n - k4 * S
    return dS, dZ


#: Plain functions of this module that compiled kernels call (compiled by
#: :mod:`gainsynth.simulation._kernels`; the circuit kernel can jit :func:`rhs3` alike).
KERNEL_FUNCTIONS = (rhs3,)
