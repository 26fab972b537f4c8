"""The speed floor of the simulator step: the bare plant-plus-products loop of a prepared design's own sizes.

The floor is what every closed-loop step must do at least: one RK4 step of the realization's Eq. 3
(:func:`lpvjax.sim.blocks.plant.plant_step`), the input rotation of Eq. 9
(:func:`lpvjax.design.lpv.to_physical_input`) and the design's three products, with the matrices of the prepared
:class:`~lpvjax.sim.prepare.SimDesign` (so of its sizes):

* ``[s; eps; y] @ M1``: every vertex's controller output and every residual vector (Eq. 9, 34);
* ``[s; mu~; y] @ M2``: every vertex's observer derivative (Eq. 6, 34), blended with equal weights when the
  vertices were not collapsed;
* ``[s; y] @ [Mt Mi]``: the tracked outputs (Eq. 8) and the main observer's innovation.

There are no random draws, no faults, no detector, no evaluation accumulators and no status checks; the
residual outputs are summed into the carry only so that the compiler keeps their products.  Each realization
starts from the step's initial carry (:func:`lpvjax.sim.step.init_state`: plant, observers, integrator).  It runs as one
``jit(vmap(scan))`` over the same realizations (initial states, plant parameters), horizon, dtype, devices,
chunk and ``unroll`` as the step (:data:`lpvjax.sim.step.SCAN_UNROLL`), so ``step rate / floor rate`` is the
fraction of the attainable speed the step reaches (:func:`lpvjax.bench.batch.run_bench`).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..choices import Layout
from ..design.lpv import to_physical_input
from ..sim.blocks.plant import plant_step
from ..sim.driver import pad_batch, realization_inputs
from ..sim.plan import Plan
from ..sim.step import SCAN_UNROLL, RealInputs, init_state

__all__ = ["floor_one", "floor_batch", "compile_floor", "best_times", "FloorTiming", "time_floor"]


def floor_one(cfg, D, x0, s0, eps0, plant, ws):
    """The bare loop of one realization over the horizon: ``(x, s, eps, acc)`` at its end.

    Parameters
    ----------
    cfg : StepConfig
        Static configuration (sizes, ``dt``, sensors, coordinates).
    D : SimDesign
        The prepared design (its ``M1``, ``M2``, ``Mt``, ``Mi``, ``u_eq``); fused layout.
    x0, s0, eps0 : arrays (12,), (n_obs,), (t,)
        Initial plant state, observer states and integrator (the step's, :func:`lpvjax.sim.step.init_state`).
    plant : PlantParams
        The realization's plant parameters (:class:`lpvjax.sim.blocks.plant.PlantParams`).
    ws : array (K, t)
        Reference at every sample.
    """
    h, m, p, t, n_obs, dt = cfg.h, cfg.m, cfg.p, cfg.t, cfg.n_obs, cfg.dt
    sidx = jnp.asarray(cfg.sensor_idx)
    M3 = jnp.concatenate([D.Mt, D.Mi], axis=1)
    blend = (lambda o: o[0]) if h == 1 else (lambda o: jnp.mean(o, axis=0))  # noqa: E731

    def body(c, w):
        x, s, eps, acc = c
        y = x[sidx]
        o1 = jnp.concatenate([s, eps, y]) @ D.M1
        mu = blend(o1[: h * m].reshape(h, m))
        u = to_physical_input(D.u_eq + mu, y[cfg.psi_sensor], cfg.coordinates, cfg.params)
        sdot = blend((jnp.concatenate([s, mu, y]) @ D.M2).reshape(h, n_obs))
        o3 = jnp.concatenate([s, y]) @ M3
        x = plant_step(x, u, dt, plant, cfg.params.g)
        acc = acc + jnp.concatenate([o1[h * m :], o3[t:]])
        return (x, s + dt * sdot, eps + dt * (w - o3[:t]), acc), None

    c0 = (x0, s0, eps0, jnp.zeros((p * (p - 1) + p,), x0.dtype))
    c, _ = jax.lax.scan(body, c0, ws, unroll=SCAN_UNROLL)
    return c


def floor_batch(cfg, D, init, real, params, ws):
    """:func:`floor_one` vmapped over realizations, each started from the step's initial carry."""

    def one(r):
        st = init_state(cfg, D, init, r, params)
        return floor_one(cfg, D, st.plant.x, st.observer.s, st.controller.eps, r.plant, ws)

    return jax.vmap(one)(real)


def _floor_inputs(plan: Plan, start: int, count: int) -> RealInputs:
    """The step's per-realization inputs of realizations ``start..start+count-1``, padded to the compiled batch."""
    real, _ = realization_inputs(plan, start, count)
    return pad_batch(real, plan.padded)


def compile_floor(plan: Plan) -> tuple[Callable[..., Any], float]:
    """The floor compiled for the plan's configuration, batch and devices: ``(run(real), compile s)``.

    The batch is sharded over ``plan.devices`` local devices as the step's (:class:`~lpvjax.sim.cache.CompileCache`).
    """
    if plan.cfg.layout != Layout.FUSED:
        raise ValueError("the floor is the fused layout's products")
    t0 = time.perf_counter()
    mesh = Mesh(np.asarray(jax.local_devices()[: plan.devices]), ("batch",))
    rows, same = NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec())
    shard = (same, same, rows, same, same)
    fn = jax.jit(functools.partial(floor_batch, plan.cfg), in_shardings=shard, out_shardings=rows)
    params = plan.params()
    args = (plan.D, plan.init, _floor_inputs(plan, 0, 1), params, plan.ws)
    spec = tuple(
        jax.tree_util.tree_map(
            lambda a, s_=s_: jax.ShapeDtypeStruct(np.shape(a), np.asarray(a).dtype, sharding=s_), a_
        )
        for a_, s_ in zip(args, shard)
    )
    compiled = fn.lower(*spec).compile()

    def run(real):
        a = (plan.D, plan.init, real, params, plan.ws)
        return compiled(*(jax.device_put(v, s_) for v, s_ in zip(a, shard)))

    return run, time.perf_counter() - t0


def best_times(run: Callable[[], Any], repeat: int) -> tuple[float, float]:
    """The shortest wall-clock and the shortest process CPU time (s) of ``repeat`` calls of ``run``.

    The CPU time (every thread of this process) is the less noisy measure of the work on a machine shared with
    other jobs: their load stretches the wall clock, not this process's CPU seconds.
    """
    wall = cpu = math.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


class FloorTiming(NamedTuple):
    """Timing of the floor (:func:`time_floor`)."""

    rate: float  # realizations per wall-clock second (best run)
    cpu_rate: float  # realizations per CPU second of this process (best run)
    compile_s: float
    finite: bool  # every final state of the first chunk finite (a diverging floor distorts the timing)


def time_floor(plan: Plan, n: int, repeat: int = 2, out: Callable[[dict], None] | None = None) -> FloorTiming:
    """Time the floor on realizations ``0..n-1`` of ``plan`` in chunks of ``plan.chunk`` (best of ``repeat``);
    ``out`` gets one JSON-able line."""
    run, compile_s = compile_floor(plan)
    chunks = [(a, min(plan.chunk, n - a)) for a in range(0, n, plan.chunk)]
    first = run(_floor_inputs(plan, *chunks[0]))
    finite = bool(all(np.all(np.isfinite(np.asarray(v))) for v in first))
    # the realizations' inputs are prepared on the host in the timing, as the step's
    wall, cpu = best_times(
        lambda: [jax.block_until_ready(run(_floor_inputs(plan, a, c))) for a, c in chunks], repeat
    )
    res = FloorTiming(rate=n / wall, cpu_rate=n / cpu, compile_s=compile_s, finite=finite)
    if out is not None:
        out(
            {
                "stage": "floor_run",
                "dtype": plan.cfg.dtype,
                "n": n,
                "repeat": repeat,
                "seconds": wall,
                "cpu_seconds": cpu,
                "realizations_per_s": res.rate,
            }
        )
    return res
