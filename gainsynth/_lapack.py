"""SciPy's BLAS/LAPACK capsules for Clarabel, without importing all of ``scipy.linalg``.

Clarabel's SDP solver calls LAPACK through the Cython modules ``scipy.linalg.cython_blas`` and
``scipy.linalg.cython_lapack``, imported by name on the first solve.  Importing them the usual
way first runs ``scipy/linalg/__init__.py``, which pulls in most of SciPy's array-API layer
(~0.3 s, more than all the solves of one ``certify``).  :func:`preload` loads the two extension
modules themselves, from the files the normal import would load, and registers them under their
own names; Clarabel then finds them in ``sys.modules``.  It is the same code either way (the same
shared objects, loaded once); a later ``import scipy.linalg`` runs its ``__init__`` as usual and
reuses them.  If anything is unexpected (SciPy missing, a different layout, ``scipy.linalg``
already imported) nothing is done and the normal import happens.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path

__all__ = ["preload"]

_NAMES = ("cython_blas", "cython_lapack")


def preload() -> bool:
    """Load ``scipy.linalg.cython_blas`` / ``cython_lapack`` without ``scipy.linalg``'s ``__init__``.

    Returns
    -------
    bool
        True if both modules are now in ``sys.modules`` (loaded here or before).
    """
    if all(f"scipy.linalg.{n}" in sys.modules for n in _NAMES):
        return True
    if "scipy.linalg" in sys.modules:
        return False                                # the normal import is under way or done
    try:
        import scipy
        base = Path(scipy.__file__).parent / "linalg"
        found = {}
        for n in _NAMES:
            path = next((base / (n + s) for s in importlib.machinery.EXTENSION_SUFFIXES
                         if (base / (n + s)).is_file()), None)
            spec = importlib.util.spec_from_file_location(f"scipy.linalg.{n}", path) if path else None
            if spec is None or spec.loader is None:
                return False
            found[n] = spec
        for spec in found.values():
            if spec.name in sys.modules:
                continue
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module
            try:
                spec.loader.exec_module(module)     # type: ignore[union-attr]
            except BaseException:
                del sys.modules[spec.name]
                raise
    except Exception:                               # pragma: no cover - any surprise: the normal import
        return False
    return True
