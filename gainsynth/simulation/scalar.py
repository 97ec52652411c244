"""The one helper the formula modules need beyond NumPy: an elementwise selection.

The formulas (:mod:`~gainsynth.simulation.kinds`, :mod:`~gainsynth.simulation.lyapunov`,
:mod:`~gainsynth.simulation.steps`) run on NumPy arrays and are compiled for the kernels.  A
selection between two already computed values is :func:`numpy.where` on arrays; the compiled
kernels replace :func:`select` by the scalar branch ``a if condition else b``
(``numba.extending.overload`` in :mod:`gainsynth.simulation._kernels`), which gives the same
values.  This module must not import numba.
"""
from __future__ import annotations

import numpy as np

__all__ = ["select"]


def select(condition, a, b):
    """``a`` where ``condition`` holds, else ``b`` (elementwise; both are evaluated).

    Parameters
    ----------
    condition : bool or ndarray of bool
    a, b : float or ndarray

    Returns
    -------
    float or ndarray
    """
    return np.where(condition, a, b)
