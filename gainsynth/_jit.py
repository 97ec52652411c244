"""numba, configured once: compiled kernels are cached in the user cache directory.

numba's default cache sits in ``__pycache__`` next to the source, i.e. inside an
installed package.  Files left there survive ``pip uninstall`` and turn the leftover
folder into a namespace package that shadows a later install, so gainsynth never
lets numba write there: :func:`njit` points numba's cache at
:func:`gainsynth._paths.cache_dir` ``/numba`` (or disables caching when that is off).

Import this module only where a kernel is compiled: it imports numba (slow).
"""
from __future__ import annotations

from typing import Any
from collections.abc import Callable

import numba
from numba.core import config as _numba_config

from gainsynth._paths import cache_dir

__all__ = ["njit", "prange", "CACHE_ENABLED"]

prange = numba.prange


def _configure() -> bool:
    if getattr(_numba_config, "CACHE_DIR", ""):   # the user chose a location (NUMBA_CACHE_DIR)
        return True
    d = cache_dir("numba")
    if d is None:
        return False
    setattr(_numba_config, "CACHE_DIR", str(d))  # noqa: B010 - no attribute in numba's stubs
    return True


#: Whether compiled kernels are cached on disk (never inside the package).
CACHE_ENABLED = _configure()


def njit(function: Callable | None = None, **options: Any):
    """``numba.njit`` with gainsynth's cache policy (``cache=`` follows :data:`CACHE_ENABLED`)."""
    options.setdefault("cache", CACHE_ENABLED)
    options.setdefault("nogil", True)
    if function is None:
        return numba.njit(**options)
    return numba.njit(**options)(function)
