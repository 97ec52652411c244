"""Where gainsynth keeps per-user caches (never inside the installed package)."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir(sub: str | None = None) -> Path | None:
    """The user cache directory, or ``None`` when caching is switched off.

    ``$GAINSYNTH_CACHE_DIR`` overrides the location and ``off`` (or an empty
    value, ``0``, ``none``) disables every on-disk cache;
    otherwise ``$XDG_CACHE_HOME/gainsynth`` or ``~/.cache/gainsynth``.

    Parameters
    ----------
    sub : str, optional
        A sub-folder for one kind of cache (``"numba"``, ...).
    """
    env = os.environ.get("GAINSYNTH_CACHE_DIR")
    if env is not None and env.strip().lower() in ("", "off", "0", "none"):
        return None
    if env:
        base = Path(env).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
        base = (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "gainsynth"
    return base / sub if sub else base
