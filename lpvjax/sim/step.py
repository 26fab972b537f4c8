"""The pure closed-loop step of ONE realization as a fold of the blocks' stages, its time scan, and the batched,
jitted entry points.

One realization (equations in ``docs/simulator.md``), sample ``k`` at ``t_k = k dt``, ``k = 0 .. K-1``: the
stages of :data:`lpvjax.sim.blocks.LOOP` that the configuration uses (:func:`lpvjax.sim.blocks.select`), in
order, each reading the sample's :class:`~lpvjax.sim.blocks.Signals` and its block's state and writing its own:

1. the random processes: ``disturbance`` ``d_k`` (held uniform), ``walk`` ``b_k``, ``gust`` ``a_k``, ``wind``
   ``w_k``; ``sensors`` (Eq. 33) ``y_k = x_k[sensor_idx] + D_d d_k + noise_k + b_k + D_f f(t_k)``;
2. ``supervisor`` (``reconfigure`` on) rewrites the sensors the loop reads (accommodated bias, replaced
   sensors); ``scheduling`` (Eq. 47) ``rho(psi)`` on the measured yaw or the ``yaw`` observer's estimate;
3. ``observer``: the products of the main observer estimate ``x_hat = z + T2 y`` (Eq. 6-7) and the bank
   residuals ``||r^k||`` (Eq. 34-35), replaced by the ``kinematic`` filters' with an IMU-driven design;
   ``detector``: the statistic the evaluation scores; ``supervisor``: its mode and what the loop reads;
4. ``controller`` (Eq. 9) ``u = to_physical_input(u_eq + mu~, psi_u)``, optionally saturated; the supervisor's
   model prediction (Eq. 4); the observers' Euler step (Eq. 6, 34), the integrator (Eq. 8), the yaw observer;
5. ``plant``: one RK4 step of Eq. 3 with the realization's parameters, ``u``, ``R d_k``, the gust and the wind
   held over the step; ``imu`` over the step and the ``kinematic`` filters' update;
6. ``evaluation``: the streaming accumulators at ``t_k`` (:mod:`lpvjax.sim.blocks.evaluation`) and the status (ok /
   diverged / nonfinite).

The carry :class:`State` and the parameters :class:`Params` have one field per block, ``()`` for a block the
configuration does not use.  :func:`step` is written for one realization; :func:`run_batch` scans it over the
horizon, vmapped over the realizations (only the random numbers are drawn for the whole batch at once, with
the realizations as their minor axis); ``jit`` is applied only by :data:`batch` and :data:`batch_traces`, the only
jitted functions of the package.  Shapes and branches are static (:class:`~lpvjax.sim.prepare.StepConfig`);
thresholds, fault parameters, initial states, keys, noise levels and the detector are traced, so sweeps over them
never recompile.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .blocks import (
    BLOCKS,
    TRACES,
    Ctx,
    Signals,
    select,
)
from .blocks.evaluation import DIVERGE_POSITION, STATUS, alarm_times
from .blocks.observer import Init
from .faults import FaultParams
from .prepare import SimDesign, StepConfig

__all__ = [
    "STATUS",
    "DIVERGE_POSITION",
    "RNG_BLOCK",
    "SCAN_UNROLL",
    "State",
    "RealInputs",
    "Params",
    "Init",
    "StepInputs",
    "step",
    "traces",
    "init_state",
    "run_batch",
    "batch",
    "batch_traces",
]

#: Samples per block of random numbers drawn ahead of the inner time scan (see :func:`run_batch`).
RNG_BLOCK = 100
#: ``unroll`` of the inner time scan (2: ~10 % faster, bit-identical; measured in docs/simulator.md).
SCAN_UNROLL = 2


#: Carry of one realization: one field per block of :data:`lpvjax.sim.blocks.BLOCKS` (its ``NAME``; ``()`` for a
#: block the configuration does not use).
State = namedtuple("State", [b.NAME for b in BLOCKS], defaults=((),) * len(BLOCKS))


class RealInputs(NamedTuple):
    """Per-realization constants (batched over realizations)."""

    key_d: Any  # (2,) uint32, disturbance stream
    key_n: Any  # (2,) uint32, noise stream
    faults: FaultParams
    k_split: Any  # () int32: first sample of the "post" window (earliest onset or split time)
    x0: Any  # (12,)
    plant: Any = None  # lpvjax.sim.blocks.plant.PlantParams of the realization (traced; a scalar per field)
    key_w: Any = None  # (2,) uint32, random-walk sensor error stream
    key_g: Any = None  # (2,) uint32, gust stream
    key_t: Any = None  # (2,) uint32, turbulence stream (lpvjax.sim.rng.TURBULENCE)
    wind: Any = None  # lpvjax.sim.blocks.wind.DrydenParams of the realization's wind (traced)
    rotor: Any = None  # lpvjax.sim.blocks.plant.DragCoefficients of the realization (traced)
    key_i: Any = None  # (2,) uint32, IMU stream (lpvjax.sim.rng.IMU)
    key_a: Any = None  # (2,) uint32, attitude-estimate error stream (lpvjax.sim.rng.TILT)
    keys: Any = None  # {block NAME: (2,) uint32 key of the stream the block declares (STREAM)}


#: Traced parameters shared by every realization of a run: one field per block with parameters, each built by its
#: block's ``params(plan)`` (``()`` for a block the configuration does not use).
Params = namedtuple(
    "Params",
    [b.NAME for b in BLOCKS if hasattr(b, "params")],
    defaults=((),) * sum(hasattr(b, "params") for b in BLOCKS),
)


class StepInputs(NamedTuple):
    k: Any  # () int32 sample index
    w: Any  # (t,) reference at t_k
    real: RealInputs
    params: Params
    start: Init  # the run's initial estimate
    draws: Any = None  # {block NAME: its random numbers of sample k} (missing: drawn in the block)


#: Per-sample signals kept by :data:`batch_traces` (with ``d``, ``psi_s``, ``gust`` and ``wind``, see :func:`traces`).
TRACED = ("x", "y", "u", "r", "f", "rho", "s", "mu", "stat", "mode", "nu", "u_m", "dR") + TRACES


def step(cfg: StepConfig, D: SimDesign, st: State, inp: StepInputs) -> tuple[State, dict[str, Any]]:
    """Advance one realization by one sample: the configuration's stages in order (pure; equations in the module
    docstring).

    Returns the carry at sample ``k + 1`` (accumulators include sample ``k``) and the per-sample signals (kept
    only by :data:`batch_traces`).
    """
    P, k = inp.params, inp.k
    t = k.astype(jnp.dtype(cfg.dtype)) * cfg.dt
    active = k >= P.evaluation.k_start  # evaluated, detector and supervisor armed
    ctx = Ctx(cfg, D, P, inp.real, k, t, inp.w, active, inp.start, inp.draws or {})
    sig: Any = Signals()  # the assembled Signals (lpvjax.sim.blocks): the core fields and the blocks'
    for stage in select(cfg)[1]:
        new, sig = stage.update(ctx, getattr(st, stage.block), sig)
        st = st._replace(**{stage.block: new})
    return st, traces(sig)


def traces(sig: Any) -> dict[str, Any]:
    """The per-sample signals of the traces: those a block made, and zeros for an absent gust or wind."""
    out = {name: getattr(sig, name) for name in TRACED if getattr(sig, name) is not None}
    zeros = jnp.zeros((3,), sig.x.dtype)
    out.update(
        d=sig.d.d,
        psi_s=sig.psi_y,
        gust=zeros if sig.gust is None else sig.gust,
        wind=zeros if sig.wind is None else sig.wind,
    )
    return out


def init_state(cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, P: Params) -> State:
    """Initial carry: every used block's ``init`` in order (the observers and the integrator start from ``y(0)``)."""
    dtype = jnp.dtype(cfg.dtype)
    ctx = Ctx(cfg, D, P, real, jnp.asarray(0, jnp.int32), jnp.asarray(0.0, dtype), start=init, draws={})
    st, sig = State(), Signals()
    for b in select(cfg)[0]:
        new, sig = b.init(ctx, sig)
        st = st._replace(**{b.NAME: new})
    return st


def run_batch(
    cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, params: Params, ks, ws, keep: bool
):
    """Scan :func:`step` over the horizon for a batch of realizations (``real`` batched on its leading axis).

    The time axis is cut into blocks of :data:`RNG_BLOCK` samples (outer scan); each block first draws the
    random numbers of every block of the loop (disturbance uniforms, noise, random walk, gust, wind, IMU) for all
    its samples and realizations at once, with the realizations as the minor axis (:mod:`lpvjax.sim.threefry`:
    the same values as a draw inside the step, so results are independent of the block and chunk sizes), then
    scans the steps (inner scan), each :func:`step` of one realization vmapped over the batch.  This is
    ``vmap(scan(step))`` with the scan and the vmap exchanged (what ``vmap`` of a scan compiles to), except
    for the draws: drawn per realization, their minor axis would be the 3-12 numbers of a sample, on which
    XLA:CPU ran the hash and ``erf_inv`` several times slower (docs/simulator.md).

    Returns the final carries (batched) and, with ``keep``, the per-sample signals ``(N, K, ...)``.
    """
    st = jax.vmap(lambda r: init_state(cfg, D, init, r, params))(real)

    def one(carry, r, k, w, d):
        return step(cfg, D, carry, StepInputs(k=k, w=w, real=r, params=params, start=init, draws=d))

    step_all = jax.vmap(one, in_axes=(0, 0, None, None, -1))  # the draws' realizations are their last axis

    def body(carry, xs):
        k, w, d = xs
        new, out = step_all(carry, real, k, w, d)
        return new, (out if keep else None)

    def block(carry, xs):
        kb, wb = xs
        draws = {b.NAME: b.draw(cfg, real, kb) for b in select(cfg)[0] if hasattr(b, "draw")}
        return jax.lax.scan(body, carry, (kb, wb, draws), unroll=SCAN_UNROLL)

    K = ks.shape[0]
    B = min(RNG_BLOCK, K)
    st, out = _scan_blocks(block, st, ks, ws, K, B, keep)
    st = jax.vmap(
        lambda s: s._replace(
            evaluation=s.evaluation._replace(
                acc=s.evaluation.acc._replace(
                    alarms=alarm_times(s.evaluation.acc.alarms, cfg.dt, s.plant.x.dtype)
                )
            )
        )
    )(st)
    if keep:
        out = jax.tree_util.tree_map(lambda a: jnp.swapaxes(a, 0, 1), out)  # (K, N, ...) -> (N, K, ...)
    return st, out


def _scan_blocks(block, st, ks, ws, K, B, keep):
    """The outer scan over blocks of ``B`` samples (and the remainder), of :func:`run_batch`."""
    nb, rem = divmod(K, B)
    split = lambda a, lo, n: a[lo : lo + n * B].reshape((n, B) + a.shape[1:])  # noqa: E731
    st, out = jax.lax.scan(block, st, (split(ks, 0, nb), split(ws, 0, nb)))
    if keep:
        out = jax.tree_util.tree_map(lambda a: a.reshape((nb * B,) + a.shape[2:]), out)
    if rem:
        st, out2 = block(st, (ks[nb * B :], ws[nb * B :]))
        if keep:
            out = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), out, out2)
    return st, out


def batch_fn(cfg: StepConfig, D, init, real, params, ks, ws) -> State:
    return run_batch(cfg, D, init, real, params, ks, ws, False)[0]


def batch_traces_fn(cfg: StepConfig, D, init, real, params, ks, ws):
    return run_batch(cfg, D, init, real, params, ks, ws, True)


#: Final carries of a batch of realizations (vmapped over ``real``), jitted once per static config and shape.
batch = jax.jit(batch_fn, static_argnums=0)
#: Final carries and full time series (for plots), jitted likewise.
batch_traces = jax.jit(batch_traces_fn, static_argnums=0)
