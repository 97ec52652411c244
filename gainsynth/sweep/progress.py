"""A one-line progress bar (rate, ETA) for sweeps, on stderr when it is a terminal."""
from __future__ import annotations

import math
import os
import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar with rate and ETA on stderr (only when enabled).

    Parameters
    ----------
    total, done : int
        Points in the grid and points already recorded.
    enabled : bool
        Draw at all.
    stream : file, optional
        Where to draw (default stderr).
    """

    def __init__(self, total: int, done: int, enabled: bool, stream: TextIO | None = None) -> None:
        self.total, self.done, self.enabled = total, done, enabled
        self.stream = stream or sys.stderr
        self.start_done = done
        self.t0 = time.perf_counter()
        self._last = 0.0

    @staticmethod
    def auto() -> bool:
        """On when stderr is a terminal and no ``CI`` environment variable is set."""
        ci = os.environ.get("CI", "")
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):
            tty = False
        return tty and ci.lower() in ("", "0", "false", "no")

    @property
    def rate(self) -> float:
        """Points per second computed by this run."""
        dt = time.perf_counter() - self.t0
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def update(self, n: int) -> None:
        """Count ``n`` more points (redraws at most every 0.1 s)."""
        self.done += n
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self._draw()

    def _draw(self) -> None:
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(width * frac) + "." * (width - int(width * frac))
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta_s = _fmt_seconds(eta) if math.isfinite(eta) else "--:--"
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {rate:6.1f} pts/s ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        """Final redraw and newline."""
        if self.enabled:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()


def _fmt_seconds(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m:02d}:{sec:02d}"
