"""Where a sweep's points run: one after another in this process (``serial``), or as Dask tasks (``dask``).

An engine takes a list of :class:`Job` (a module-level function and picklable arguments) and yields
``(job, result)`` pairs as the jobs finish; the sweep writes each point file as its result arrives, so
an interrupted run keeps every finished point and resumes the same way with either engine.

The Dask engine starts a :class:`distributed.LocalCluster` of single-threaded worker processes
(spawned, not forked: a forked JAX runtime is not safe) or connects to an existing scheduler.  Every
worker configures JAX (:func:`setup_worker`: 64-bit floats and JAX's persistent compilation cache)
before its first computation, compiles the simulator once and reuses it for every point it runs.
Dask is an optional dependency (``pip install 'lpvjax[dask]'``), imported only by this engine.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ...choices import Engine, values
from ...errors import ConfigError, LpvjaxError
from ...runtime import default_compile_cache, enable_compile_cache  # re-exported: the workers' set-up

__all__ = [
    "ENGINES",
    "DASK_HINT",
    "Job",
    "WorkerSetup",
    "SerialEngine",
    "DaskEngine",
    "make_engine",
    "setup_worker",
    "enable_compile_cache",
    "default_compile_cache",
    "import_dask",
]

#: The engines ``lpvjax sweep --engine`` offers.
ENGINES = values(Engine)
#: How to get the Dask engine (said by the error when Dask is missing).
DASK_HINT = "pip install 'lpvjax[dask]'"
#: ``--compile-cache`` values that turn the persistent compilation cache off.
CACHE_OFF = ("none", "off")


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work: ``fn(*args)``; ``key`` names it (unique within a run), ``label`` for progress lines.

    ``members``: for a job that computes several points at once (:func:`lpvjax.evaluate.sweep.groups.group_jobs`),
    ``(key, index, label)`` of each, in the order of its results (empty: the job is one point).
    """

    key: str
    fn: Callable[..., Any]
    args: tuple
    label: str = ""
    index: int = 0
    members: tuple = ()


@dataclasses.dataclass(frozen=True)
class WorkerSetup:
    """What a worker process sets before its first JAX computation (picklable, sent with every task).

    Attributes
    ----------
    x64 : bool
        ``jax_enable_x64``, as in the client (the CLI's :func:`lpvjax.runtime.configure`).
    compile_cache : str or None
        Folder of JAX's persistent compilation cache; ``"auto"``: :func:`default_compile_cache` as the
        worker sees it (its own user cache folder); ``None``: no persistent cache.
    """

    x64: bool = True
    compile_cache: str | None = "auto"


_SETUP: list[WorkerSetup] = []  # what this process was set up with (at most one entry)


def setup_worker(setup: WorkerSetup) -> None:
    """Configure this (worker) process for lpvjax once: JAX runtime first, then the compile cache.

    Called at the start of every Dask task; later calls with the same setup do nothing.
    """
    if _SETUP and _SETUP[0] == setup:
        return
    from ...runtime import configure

    configure(x64=setup.x64)
    if setup.compile_cache is not None:
        enable_compile_cache(
            default_compile_cache() if setup.compile_cache == "auto" else setup.compile_cache
        )
    _SETUP[:] = [setup]


def _run_task(setup: WorkerSetup, fn: Callable[..., Any], args: tuple) -> tuple[str, Any, dict]:
    """The Dask task around a job: set the worker up, run ``fn(*args)``.

    A deliberate error (:class:`~lpvjax.errors.LpvjaxError`) is returned, not raised, so that Dask does not
    retry it (retries are for lost workers and crashes); the client raises it.
    """
    setup_worker(setup)
    info = {"pid": os.getpid(), "start": time.time()}
    try:
        out = fn(*args)
    except LpvjaxError as exc:
        return "error", exc, info
    info["end"] = time.time()
    return "ok", out, info


def _warm_task(fn: Callable[..., Any], args: tuple) -> float:
    """Run ``fn(*args)`` (a simulation) for its side effect, compiling; the seconds it compiled."""
    res = fn(*args)
    return float((getattr(res, "meta", None) or {}).get("compile_s") or 0.0)


class SerialEngine:
    """Today's loop: every job in this process, in order (the simulator's lines and bars as before)."""

    name = Engine.SERIAL
    workers = 1

    def share(self, obj: Any) -> Any:
        """``obj`` itself (the Dask engine sends it to the workers once)."""
        return obj

    def warm(self, fn: Callable[..., Any], args: tuple) -> None:
        """Nothing (the Dask engine runs ``fn(*args)`` once on every worker ahead of the jobs)."""

    def results(self, jobs: Sequence[Job]) -> Iterator[tuple[Job, Any]]:
        """Run the jobs one by one, yielding each with its result."""
        for job in jobs:
            yield job, job.fn(*job.args)

    def describe(self) -> str:
        return "serial (this process)"

    def close(self) -> None:
        pass

    def __enter__(self) -> SerialEngine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def import_dask(option: str = "--engine dask") -> tuple[Any, Any]:
    """``(dask, distributed)``, or a :class:`ConfigError` saying how to install them."""
    try:
        dask = importlib.import_module("dask")
        distributed = importlib.import_module("distributed")
    except ImportError as exc:
        raise ConfigError(f"{option}: Dask is not installed ({exc.name or exc}); {DASK_HINT}") from None
    return dask, distributed


class DaskEngine:
    """Jobs as Dask tasks on a local cluster of worker processes, or on an existing scheduler.

    Parameters
    ----------
    workers : int, optional
        Start a :class:`distributed.LocalCluster` of this many single-threaded worker processes (spawned).
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:PORT``) to use instead; its workers need lpvjax.
    setup : WorkerSetup
        What every worker sets before its first computation.
    timeout : float
        Seconds to wait for ``scheduler`` before giving up.
    retries : int
        Dask's ``retries=`` of every task: how often a task that crashed (an exception other than a
        deliberate :class:`~lpvjax.errors.LpvjaxError`) runs again.  A task whose worker was lost (killed,
        out of memory) is rescheduled by the scheduler itself, up to
        ``distributed.scheduler.allowed-failures`` (3) times.

    Raises
    ------
    ConfigError
        Dask not installed, neither or both of ``workers``/``scheduler``, an unreachable scheduler.
    """

    name = Engine.DASK

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        setup: WorkerSetup = WorkerSetup(),
        timeout: float = 10.0,
        retries: int = 2,
    ) -> None:
        dask, distributed = import_dask()
        if (workers is None) == (scheduler is None):
            raise ConfigError(
                "--engine dask: give --workers N (a local cluster) or --scheduler ADDRESS (an "
                "existing one), not both"
            )
        if workers is not None and workers < 1:
            raise ConfigError(f"--workers: must be an integer >= 1, got {workers}")
        self.setup, self.retries, self.cluster = setup, int(retries), None
        self._distributed = distributed
        self.task_info: list[dict] = []
        self._shared: dict[int, tuple[Any, Any]] = {}
        self._warm: list[Any] = []
        self.warm_info: list[dict] = []
        config = {"distributed.worker.multiprocessing-method": "spawn"}  # never fork a process holding JAX
        with dask.config.set(config):
            if scheduler is not None:
                _probe(distributed, scheduler, timeout)
                client = distributed.Client.__new__(distributed.Client)
                try:
                    client.__init__(scheduler, timeout=timeout, set_as_default=False)
                except Exception as exc:  # noqa: BLE001 -- OSError, TimeoutError, or a handshake with a non-scheduler
                    with contextlib.suppress(Exception):
                        client.close(timeout=1)
                    raise _unreachable(scheduler, timeout, exc) from None
                self.client = client
            else:
                assert workers is not None  # checked above: exactly one of workers and scheduler
                self.cluster = distributed.LocalCluster(
                    n_workers=int(workers),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                    scheduler_port=0,
                )
                self.client = distributed.Client(self.cluster, set_as_default=False)
        self.address = self.client.scheduler.address

    @property
    def workers(self) -> int:
        """Workers connected now (at least 1)."""
        return max(len(self.client.scheduler_info().get("workers", {})), 1)

    def describe(self) -> str:
        where = "local cluster" if self.cluster is not None else "scheduler"
        return f"dask, {where} {self.address} with {self.workers} workers"

    def share(self, obj: Any) -> Any:
        """Send ``obj`` to every worker once; a future that tasks take in its place (the same for the same obj)."""
        if id(obj) not in self._shared:
            self._shared[id(obj)] = (obj, self.client.scatter(obj, broadcast=True, hash=False))
        return self._shared[id(obj)][1]

    def warm(self, fn: Callable[..., Any], args: tuple) -> None:
        """Run ``fn(*args)`` once on every worker now, in the background, and drop the result.

        The sweep calls it with one point of its shape (dummy thresholds) before tuning, so each worker
        sets itself up and compiles the simulator (or loads it from the persistent cache) while the client
        tunes, instead of after.  Its errors are ignored (the real points raise them).
        """
        for i, addr in enumerate(self.client.scheduler_info().get("workers", {})):
            self._warm.append(
                self.client.submit(
                    _run_task,
                    self.setup,
                    _warm_task,
                    (fn, args),
                    pure=False,
                    key=f"lpvjax-warm-{i}-{id(self)}-{len(self._warm)}",
                    workers=[addr],
                    allow_other_workers=False,
                )
            )

    def _end_warm(self) -> None:
        """Record the warm-ups that finished (``warm_info``: pid, compile seconds); cancel the others."""
        for fut in self._warm:
            if fut.done() and fut.status == "finished":
                status, out, info = fut.result()
                if status == "ok":
                    self.warm_info.append(info | {"compile_s": out})
        self.client.cancel(self._warm)
        self._warm = []

    def results(self, jobs: Sequence[Job]) -> Iterator[tuple[Job, Any]]:
        """Submit every job and yield ``(job, result)`` as they finish (any order).

        Raises the first deliberate error a job returns, or the exception of a job that failed for good;
        the other jobs are cancelled then (finished ones have been yielded already).
        """
        if not jobs:
            self._end_warm()
            return
        futures = {}
        for job in jobs:
            fut = self.client.submit(
                _run_task,
                self.setup,
                job.fn,
                job.args,
                key=f"lpvjax-{job.key}",
                pure=False,
                retries=self.retries,
            )
            futures[fut] = job
        try:
            for fut in self._distributed.as_completed(futures, loop=self.client.loop):
                status, out, info = fut.result()
                if status == "error":
                    raise out
                self.task_info.append(info | {"key": futures[fut].key})
                yield futures[fut], out
        finally:
            self.client.cancel([f for f in futures if not f.done()])
            self._end_warm()

    def close(self) -> None:
        """Disconnect (and stop the local cluster with its worker processes)."""
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _unreachable(scheduler: str, timeout: float, exc: BaseException) -> ConfigError:
    return ConfigError(
        f"--scheduler {scheduler}: cannot connect within {timeout:g} s "
        f"({' '.join(str(exc).split())[:120]}); start one with 'dask scheduler' (and "
        "'dask worker ADDRESS'), or use --workers N for a local cluster"
    )


def _probe(distributed: Any, scheduler: str, timeout: float) -> None:
    """A plain TCP connection to a ``tcp://`` scheduler first: a failed :class:`distributed.Client` leaves
    noise on stderr when it is collected."""
    import socket

    try:
        proto, loc = distributed.comm.parse_address(scheduler)
        host, port = distributed.comm.get_address_host_port(scheduler) if proto == "tcp" else (None, None)
    except ValueError as exc:
        raise ConfigError(
            f"--scheduler {scheduler}: not a scheduler address "
            f"({' '.join(str(exc).split())[:120]}); give tcp://HOST:PORT"
        ) from None
    if host is None:
        return
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise _unreachable(scheduler, timeout, exc) from None


def make_engine(
    engine: str = Engine.SERIAL,
    workers: int | None = None,
    scheduler: str | None = None,
    compile_cache: str | None = None,
    timeout: float = 10.0,
) -> SerialEngine | DaskEngine:
    """The engine the CLI options ask for, checked before any work (one-line :class:`ConfigError`).

    Parameters
    ----------
    engine : Engine
    workers : int, optional
        Dask: local cluster size.
    scheduler : str, optional
        Dask: an existing scheduler's address.
    compile_cache : str, optional
        Dask workers' persistent compilation cache folder (default: :func:`default_compile_cache` on
        each worker); ``"none"`` turns it off.
    timeout : float
        Seconds to wait for ``scheduler``.

    Returns
    -------
    SerialEngine or DaskEngine
        Started (a Dask cluster is up, or the scheduler connected); the caller closes it.
    """
    if engine not in ENGINES:
        raise ConfigError(f"--engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == Engine.SERIAL:
        for opt, v in (("--workers", workers), ("--scheduler", scheduler)):
            if v is not None:
                raise ConfigError(
                    f"{opt}: applies to --engine dask only (the serial engine runs in this process)"
                )
        return SerialEngine()
    import jax

    if not compile_cache:
        cache: str | None = "auto"  # each worker's own default_compile_cache()
    elif compile_cache.lower() in CACHE_OFF:
        cache = None
    else:
        cache = str(Path(compile_cache).expanduser().resolve())  # the client's folder, as the workers see it
    if workers is None and scheduler is None:
        workers = os.cpu_count() or 1
    return DaskEngine(
        workers=workers,
        scheduler=scheduler,
        timeout=timeout,
        setup=WorkerSetup(x64=bool(jax.config.read("jax_enable_x64")), compile_cache=cache),
    )
