"""Compiled batch functions, one per static configuration and argument shapes (an object, not a global)."""

from __future__ import annotations

import time
from typing import Any, Callable

import jax
import numpy as np

from .step import batch, batch_traces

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

    def get(self, cfg, devices: int, args, on_compile: Callable[[float], None] | None = None) -> tuple[Callable, float]:
        """The compiled batch function for ``(cfg, devices, shapes of args)`` and the seconds compiled now.

        ``on_compile(estimate_s)`` is called just before a compilation starts (not when the function is cached).
        """
        key = ("batch", cfg, devices, _signature(args))
        if key in self._fns:
            return self._fns[key], 0.0
        if on_compile is not None:
            on_compile(self.estimate())
        t0 = time.perf_counter()
        if devices > 1:
            fn = jax.pmap(lambda D, init, real, shared, ks, ws: batch(cfg, D, init, real, shared, ks, ws),
                          in_axes=(None, None, 0, None, None, None))
            compiled = fn.lower(*args).compile()
        else:
            compiled = batch.lower(cfg, *args).compile()
        self._fns[key] = compiled
        self.compiles += 1
        self.last_compile_s = time.perf_counter() - t0
        return compiled, self.last_compile_s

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
