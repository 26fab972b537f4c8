"""Compiled batch functions, one per static configuration and argument shapes (an object, not a global)."""

from __future__ import annotations

import time
from typing import Any, Callable

import jax
import numpy as np

from .step import batch, batch_traces

__all__ = ["CompileCache", "COMPILE_CACHE"]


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

    def get(self, cfg, devices: int, args) -> tuple[Callable, float]:
        """The compiled batch function for ``(cfg, devices, shapes of args)`` and the seconds compiled now."""
        key = ("batch", cfg, devices, _signature(args))
        if key in self._fns:
            return self._fns[key], 0.0
        t0 = time.perf_counter()
        if devices > 1:
            fn = jax.pmap(lambda D, init, real, shared, ks, ws: batch(cfg, D, init, real, shared, ks, ws),
                          in_axes=(None, None, 0, None, None, None))
            compiled = fn.lower(*args).compile()
        else:
            compiled = batch.lower(cfg, *args).compile()
        self._fns[key] = compiled
        self.compiles += 1
        return compiled, time.perf_counter() - t0

    def get_traces(self, cfg, args) -> Callable:
        """The compiled :data:`~lpvjax.sim.step.batch_traces` for ``(cfg, shapes of args)``."""
        key = ("traces", cfg, _signature(args))
        if key not in self._fns:
            self._fns[key] = batch_traces.lower(cfg, *args).compile()
            self.trace_compiles += 1
        return self._fns[key]

    def clear(self) -> None:
        self._fns.clear()


#: The process's default cache (a run may pass its own).
COMPILE_CACHE = CompileCache()
