"""Compiled batch functions, one per static configuration and argument shapes (an object, not a global).

A batch is sharded over ``devices`` JAX devices along its realization axis: one ``jax.jit`` with
``NamedSharding(Mesh(devices, ("batch",)), P("batch"))`` on the per-realization inputs and outputs, every other
input replicated.  Realizations are independent, so each device runs its share with no communication; the
same code runs on host (CPU) devices and on GPUs.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .step import batch_fn, batch_traces

__all__ = ["CompileCache", "COMPILE_CACHE", "COMPILE_ESTIMATE_S"]

#: Typical compile time of one batch function (s; measured 5-7 s float64 on 2 cores): the first
#: "compiling (one-time, ~N s)" notice says this until a compile in this process was timed.
COMPILE_ESTIMATE_S = 6.0


def _signature(args) -> str:
    return str(jax.tree_util.tree_map(lambda a: (np.shape(a), np.asarray(a).dtype.str), args))


class CompileCache:
    """Ahead-of-time compiled :data:`~lpvjax.sim.step.batch` calls, keyed by static config, devices and shapes.

    ``compiles`` counts compilations: a sweep over traced parameters (magnitudes, onsets, thresholds,
    sensors, disturbance and noise levels) must not raise it.
    """

    def __init__(self) -> None:
        self._fns: dict[Any, Callable] = {}
        self.compiles = 0
        self.trace_compiles = 0
        self.last_compile_s: float | None = None

    def estimate(self) -> float:
        """Seconds the next compile will take, roughly (the last one timed here, else :data:`COMPILE_ESTIMATE_S`)."""
        return self.last_compile_s if self.last_compile_s is not None else COMPILE_ESTIMATE_S

    def get(
        self, cfg, devices: int, args, on_compile: Callable[[float], None] | None = None
    ) -> tuple[Callable, float]:
        """The compiled batch function for ``(cfg, devices, shapes of args)`` and the seconds compiled now.

        ``on_compile(estimate_s)`` is called just before a compilation starts (not when the function is cached).
        """
        key = ("batch", cfg, devices, _signature(args))
        if key in self._fns:
            return self._fns[key], 0.0
        if on_compile is not None:
            on_compile(self.estimate())
        t0 = time.perf_counter()
        mesh = Mesh(np.asarray(jax.local_devices()[:devices]), ("batch",))
        rows, same = NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec())
        # (D, init, real, shared, ks, ws): only the realizations are split; the outputs stay split
        shard = (same, same, rows, same, same, same)
        fn = jax.jit(functools.partial(batch_fn, cfg), in_shardings=shard, out_shardings=rows)
        placed = tuple(
            jax.tree_util.tree_map(
                lambda a, s_=s_: jax.ShapeDtypeStruct(np.shape(a), np.asarray(a).dtype, sharding=s_), a_
            )
            for a_, s_ in zip(args, shard)
        )
        compiled = fn.lower(*placed).compile()

        def run(*a):
            return compiled(*(jax.device_put(x, s_) for x, s_ in zip(a, shard)))

        self._fns[key] = run
        self.compiles += 1
        self.last_compile_s = time.perf_counter() - t0
        return run, self.last_compile_s

    def get_traces(self, cfg, args, on_compile: Callable[[float], None] | None = None) -> Callable:
        """The compiled :data:`~lpvjax.sim.step.batch_traces` for ``(cfg, shapes of args)`` (``on_compile``: as
        :meth:`get`)."""
        key = ("traces", cfg, _signature(args))
        if key not in self._fns:
            if on_compile is not None:
                on_compile(self.estimate())
            self._fns[key] = batch_traces.lower(cfg, *args).compile()
            self.trace_compiles += 1
        return self._fns[key]

    def clear(self) -> None:
        self._fns.clear()


#: The process's default cache (a run may pass its own).
COMPILE_CACHE = CompileCache()
