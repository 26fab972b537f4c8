"""Figures drawn into files by worker processes while the report goes on building the next ones.

Building a figure (its artists) is cheap; drawing it into PNG bytes is most of a report's time.  Within a
:func:`rendering` block, :func:`lpvjax.evaluate.report.plots.save_figure` hands each figure, pickled, to a
pool of ``spawn``-started processes, which draw it and send the bytes back; the parent writes each file
atomically when its bytes arrive and, at :func:`wait` or at the block's end, has written every one.  A figure
that does not pickle (e.g. one with a lambda formatter) is drawn in the parent.  The files are the same
bytes either way: the same figure drawn by the same matplotlib.

This module imports only matplotlib and the standard library, so that a worker starts in about a second.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import multiprocessing
import os
import pickle
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

__all__ = ["rendering", "submit", "wait", "draw", "default_workers"]


def draw(blob: bytes, formats: Sequence[str], dpi: int) -> list[bytes]:
    """The pickled figure ``blob`` drawn in each format (a worker's task)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = pickle.loads(blob)
    out = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=str(fmt), dpi=dpi, bbox_inches="tight")
        out.append(buf.getvalue())
    plt.close(fig)
    return out


class _Pool:
    """The workers of one :func:`rendering` block and the files still to write."""

    def __init__(self, workers: int, write: Callable[[Path, bytes], None]) -> None:
        self.executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        self.write = write
        self.pending: list[tuple[Future, list[Path]]] = []

    def wait(self) -> None:
        pending, self.pending = self.pending, []
        for fut, paths in pending:
            for p, data in zip(paths, fut.result(), strict=True):
                self.write(p, data)


_POOL: contextvars.ContextVar[_Pool | None] = contextvars.ContextVar("lpvjax_render_pool", default=None)


def default_workers() -> int:
    """Worker processes of a :func:`rendering` block: ``$LPVJAX_RENDER_WORKERS`` if set (0: none, every
    figure drawn in this process), else one per core beyond the parent's, at least one."""
    env = os.environ.get("LPVJAX_RENDER_WORKERS", "").strip()
    if env:
        try:
            return max(0, int(env))
        except ValueError:
            raise ValueError(
                f"LPVJAX_RENDER_WORKERS={env!r}: must be a whole number (0: no workers)"
            ) from None
    return max(1, (os.cpu_count() or 1) - 1)


@contextlib.contextmanager
def rendering(write: Callable[[Path, bytes], None], workers: int | None = None) -> Iterator[None]:
    """Within the block, figures are drawn by ``workers`` processes; every file is written when it ends.

    Parameters
    ----------
    write : callable
        ``write(path, data)``, the atomic file writer.
    workers : int, optional
        Default :func:`default_workers`; 0 draws every figure in this process.
    """
    n = default_workers() if workers is None else int(workers)
    if n <= 0:
        yield
        return
    pool = _Pool(n, write)
    token = _POOL.set(pool)
    try:
        yield
        pool.wait()
    finally:
        _POOL.reset(token)
        pool.executor.shutdown(wait=True, cancel_futures=True)


def submit(fig, paths: Sequence[Path], formats: Sequence[str], dpi: int) -> bool:
    """Hand ``fig`` to the enclosing :func:`rendering` block's workers; ``False`` (nothing done) outside one
    or when the figure does not pickle."""
    pool = _POOL.get()
    if pool is None:
        return False
    try:
        blob = pickle.dumps(fig)
    except Exception:  # a figure that does not pickle is drawn in this process
        return False
    pool.pending.append((pool.executor.submit(draw, blob, list(formats), dpi), list(paths)))
    return True


def wait() -> None:
    """Write every figure handed to the enclosing :func:`rendering` block so far (nothing outside one)."""
    pool = _POOL.get()
    if pool is not None:
        pool.wait()
