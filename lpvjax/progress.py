"""One progress reporter for every long loop (flights of a simulation, points of a sweep, LMI stages).

Built on ``tqdm``: on a terminal it draws one bar that tqdm redraws in place (at most every
``mininterval`` seconds); otherwise it prints a plain line per update (at most one every ``mininterval``
seconds, and always the last one), so logs stay line-based.  The rate and the ETA are this module's own:
they count only the units computed in this run (not those reused from disk) over the time spent
computing them, which excludes the time spent compiling (``exclude``); tqdm's own rate would count both.
They start at the first computed update, whose units are left out: the time before it holds more than the
compile time it reports (tracing, the first transfers and allocations, the set-up of the run) and would make
the first ETAs several times too long; until a second computed update the rate and the ETA read
``?``.

Every computation that reports reads one :class:`Reporter` (its log and whether to draw bars) from the
innermost :func:`reporting` block (:func:`ambient`); none takes log or progress arguments.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any, TextIO

from tqdm import tqdm

__all__ = ["Progress", "Reporter", "reporting", "ambient"]

#: Seconds between two redraws on a terminal, or two printed lines otherwise (the last one always prints).
MININTERVAL = 0.5


class Progress:
    """Progress over ``total`` units (realizations, points, LMI stages).

    Parameters
    ----------
    total : int
        Units to do.
    unit : str
        Name of a unit, e.g. ``"realizations"``.
    enabled : bool
        ``False``: silent (``--quiet``).
    stream : file, optional
        Default ``sys.stderr``.

    Attributes
    ----------
    done : int
        Units finished (computed or reused).
    computed : int
        Units computed in this run (the rate's numerator).
    excluded : float
        Seconds not counted in the rate (compilation).
    """

    #: (time, computed, excluded) at the first computed update: where the rate starts (``None`` before it).
    _start: tuple[float, int, float] | None

    def __init__(self, total: int, unit: str, enabled: bool = True, stream: TextIO | None = None):
        self.total, self.unit, self.enabled = int(total), unit, bool(enabled)
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.done = 0
        self.computed = 0
        self.excluded = 0.0
        self._start = None
        self._last_line = -float("inf")
        self._bar = None
        if self.enabled and self.tty:
            self._bar = tqdm(
                total=self.total,
                unit=f" {unit}",
                file=self.stream,
                mininterval=MININTERVAL,
                dynamic_ncols=True,
                leave=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt}{unit} [{elapsed}{postfix}]",
            )

    def rate(self) -> float:
        """Units computed after the first computed update per second of computing since it (compile time and
        reused units excluded); 0 while unknown (before a second computed update)."""
        if self._start is None or self.computed == self._start[1]:
            return 0.0
        t1, c1, x1 = self._start
        busy = max(time.perf_counter() - t1 - (self.excluded - x1), 1e-9)
        return (self.computed - c1) / busy

    def eta(self) -> float | None:
        """Seconds left at :meth:`rate` (``None`` while unknown)."""
        r = self.rate()
        return (self.total - self.done) / r if r > 0 else None

    def _rate_text(self) -> str:
        r = self.rate()
        return f"{r:.3g}/s" if r > 0 else "?/s"

    def _eta_text(self) -> str:
        eta = self.eta()
        return f"eta {eta:4.0f} s" if eta is not None else "eta   ? s"

    def update(self, units: int, computed: bool = True, exclude: float = 0.0, label: str = "") -> None:
        """Record ``units`` finished (``computed``: in this run, not reused), ``exclude`` s of compile time."""
        self.done += int(units)
        self.computed += int(units) if computed else 0
        self.excluded += float(exclude)
        if computed and units and self._start is None:  # the rate starts here (see the module docstring)
            self._start = (time.perf_counter(), self.computed, self.excluded)
        if not self.enabled:
            return
        rate = self._rate_text()
        tail = f"  {label[:40]}" if label else ""
        if self._bar is not None:
            # tqdm puts its own ", " before a postfix: no second one (the bar read "[00:09, , 0.669/s, ...")
            self._bar.set_postfix_str(f"{rate}, {self._eta_text()}{tail}", refresh=False)
            self._bar.update(int(units))
            if self.done >= self.total:
                self.close()
            return
        now = time.perf_counter()
        if self.done < self.total and now - self._last_line < MININTERVAL:
            return
        self._last_line = now
        w = 24
        fill = int(w * min(self.done, self.total) / max(self.total, 1))
        self.stream.write(
            f"[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} {self.unit}, {rate}, "
            f"{now - self.t0:.0f} s, {self._eta_text()}{tail}\n"
        )
        self.stream.flush()

    def write(self, message: str) -> None:
        """Print a line without breaking the bar (silent when disabled)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(message, file=self.stream)
        else:
            self.stream.write(message + "\n")
            self.stream.flush()

    def wrap(self, log: Callable[[str], None]) -> Callable[[str], None]:
        """``log`` made safe to call while the bar is drawn (tqdm clears it, ``log`` prints, it is redrawn)."""

        def safe(message: str) -> None:
            if self._bar is None:
                log(message)
            else:
                with tqdm.external_write_mode(file=self.stream):
                    log(message)

        return safe

    def close(self) -> None:
        """End the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclasses.dataclass(frozen=True)
class Reporter:
    """Where long computations report: their informational lines and their progress bars.

    The one channel of reporting (:func:`reporting`, :func:`ambient`): the design synthesis, the simulator,
    threshold tuning, the sweep and ``lpvjax paper`` read the innermost :func:`reporting` block's reporter and
    take no log or progress arguments, so it also reaches the simulator through code that only passes a
    runner's six arguments (:class:`lpvjax.evaluate.decisions.points.Runner`, which the tests replace with fake
    simulators, and a sweep engine's picklable tasks).  The default reporter is silent.

    Attributes
    ----------
    log : callable or None
        Where informational lines go (``"compiling ..."``, ``"tune: ..."``, a synthesis' stages); ``None``:
        nowhere (the simulator's compile notice then goes to its progress bar's stream, shown with the bar).
    progress : bool
        Whether long loops draw a progress bar on stderr (``False``: ``--quiet``).
    bar : Progress or None
        A bar that an enclosing computation opened and that the simulations run inside it advance instead of
        drawing their own (threshold tuning: one bar over its tuning and validation flights).
    """

    log: Callable[[str], None] | None = None
    progress: bool = False
    bar: Progress | None = None

    def say(self, message: str) -> None:
        """Pass an informational line to :attr:`log` (nothing without one)."""
        if self.log is not None:
            self.log(message)

    def replace(self, **changes: Any) -> Reporter:
        """A copy with ``changes`` (``log``, ``progress``, ``bar``)."""
        return dataclasses.replace(self, **changes)

    def prefixed(self, prefix: str) -> Reporter:
        """The same reporter, each line prefixed (a nested computation's lines, indented)."""
        log = self.log
        return self if log is None else self.replace(log=lambda message: log(prefix + message))

    def open(self, total: int, unit: str) -> Progress:
        """A new progress bar over ``total`` units, drawn when :attr:`progress` is set."""
        return Progress(total, unit, enabled=self.progress)


_AMBIENT: contextvars.ContextVar[Reporter] = contextvars.ContextVar("lpvjax_reporting", default=Reporter())  # noqa: B039 (immutable)


@contextlib.contextmanager
def reporting(reporter: Reporter) -> Iterator[Reporter]:
    """Within the block, every computation reports to ``reporter`` (e.g. ``with reporting(Reporter(print,
    progress=True)): simulate(...)``; the CLI opens one per command)."""
    token = _AMBIENT.set(reporter)
    try:
        yield reporter
    finally:
        _AMBIENT.reset(token)


def ambient() -> Reporter:
    """The innermost :func:`reporting` block's reporter (outside any: the silent ``Reporter()``)."""
    return _AMBIENT.get()
