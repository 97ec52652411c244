"""The closed loop (44) of the vector super-twisting controller.

    S' = -k1 S/||S||^(1/2) - k2 S + Z + xi
    Z' = -k3 S/||S||        - k4 S

At S = 0 the discontinuous terms are taken as 0 (the value selected by the
Filippov set that keeps the state there when it can).
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from gainsynth.gains import Gains


def rhs(S: np.ndarray, Z: np.ndarray, xi: np.ndarray, gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Right-hand side of (44), batched over leading axes (last axis has size 3).

    Returns ``(dS, dZ)``; safe at S = 0 (no NaN).
    """
    k1, k2, k3, k4 = gains.as_tuple()
    n = np.linalg.norm(S, axis=-1, keepdims=True)
    safe = np.where(n > 0, n, 1.0)
    u = np.where(n > 0, S / safe, 0.0)
    dS = -k1 * np.sqrt(n) * u - k2 * S + Z + xi
    dZ = -k3 * u - k4 * S
    return dS, dZ


def symbols():
    """SymPy symbols of the loop: S, Z, xi (3-vectors), gains k1..k4 (positive)."""
    S = sp.Matrix(sp.symbols("s1:4", real=True))
    Z = sp.Matrix(sp.symbols("z1:4", real=True))
    xi = sp.Matrix(sp.symbols("xi1:4", real=True))
    k = sp.symbols("k1:5", positive=True)
    return S, Z, xi, k


def symbolic_rhs(S, Z, xi, k):
    """(44) as SymPy expressions (S != 0)."""
    k1, k2, k3, k4 = k
    n = sp.sqrt((S.T * S)[0, 0])
    dS = -k1 * S / sp.sqrt(n) - k2 * S + Z + xi
    dZ = -k3 * S / n - k4 * S
    return dS, dZ
