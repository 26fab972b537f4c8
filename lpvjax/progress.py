"""One progress reporter for every long loop (chunks of a simulation, points of a sweep).

On a terminal it redraws one line (``\\r``); otherwise it prints a line per update, so logs stay
line-based.  The rate and ETA exclude the time spent compiling (``exclude``), which is reported apart.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Progress over ``total`` units (realizations, points).

    Parameters
    ----------
    total : int
        Units to do.
    unit : str
        Name of a unit, e.g. ``"realizations"``.
    enabled : bool
        ``False``: silent.
    stream : file, optional
        Default ``sys.stderr``.
    """

    def __init__(self, total: int, unit: str, enabled: bool = True, stream: TextIO | None = None):
        self.total, self.unit, self.enabled = int(total), unit, bool(enabled)
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = 0          # units finished (computed or reused)
        self.computed = 0      # units computed in this run (the rate's numerator)
        self.excluded = 0.0    # seconds not counted in the rate (compilation)

    def update(self, units: int, computed: bool = True, exclude: float = 0.0, label: str = "") -> None:
        """Record ``units`` finished (``computed``: in this run, not reused), ``exclude`` s of compile time."""
        self.done += int(units)
        self.computed += int(units) if computed else 0
        self.excluded += float(exclude)
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        busy = max(el - self.excluded, 1e-9)
        rate = self.computed / busy if self.computed else 0.0
        left = self.total - self.done
        eta = f"eta {left / rate:4.0f} s" if rate > 0 else "eta   ? s"
        w = 24
        fill = int(w * self.done / max(self.total, 1))
        msg = (f"[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} {self.unit}, {rate:.3g}/s, "
               f"{el:.0f} s, {eta}" + (f"  {label[:40]}" if label else ""))
        self.stream.write(("\r" + msg) if self.tty else (msg + "\n"))
        if self.tty and self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()
