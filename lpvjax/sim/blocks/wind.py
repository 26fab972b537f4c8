"""Wind (:mod:`lpvjax.sim.dryden`): Dryden turbulence advected by the flight's mean wind, world frame (m/s).

State: the five filter states ``x_k`` and the world wind ``w_k``; ``x_0 = n_0``, ``x_k = Phi x_{k-1} + Gamma n_k``
with the realization's traced :class:`~lpvjax.sim.dryden.DrydenParams` (``real.wind``, host-computed by
:func:`lpvjax.sim.wind.wind_params`) and the normals of stream :data:`lpvjax.sim.rng.TURBULENCE`.  ``w_k`` is
held over the plant's RK4 step, where it enters the rotor drag on the airspeed (:mod:`.plant`).  Without a wind
in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from .. import dryden, threefry
from ..prepare import StepConfig

__all__ = ["State", "draw", "init", "update", "velocity", "value"]


class State(NamedTuple):
    x: Any  # (5,) filter states of the last sample, x_k
    w: Any  # (3,) world-frame wind velocity w_k (m/s, z down)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), 5, N)`` (``None`` without
    wind)."""
    return threefry.normals(real.key_t, ks, dryden.N_STATES) if cfg.wind else None


def init(cfg: StepConfig, dtype) -> State | tuple:
    return State(x=jnp.zeros((dryden.N_STATES,), dtype), w=jnp.zeros((3,), dtype)) if cfg.wind else ()


def update(cfg: StepConfig, st: State | tuple, real, k, nt) -> State | tuple:
    """``x_k``, ``w_k`` from ``x_{k-1}`` and the sample's normals (stationary start at ``k = 0``)."""
    if not cfg.wind:
        return ()
    P = real.wind
    n = nt.astype(st.x.dtype)
    x = jnp.where(k == 0, dryden.init(P, n), P.Phi @ st.x + P.Gamma @ n)
    return State(x=x, w=dryden.output(P, x))


def velocity(st: State | tuple):
    """The wind the plant's drag reads (``None``: no wind)."""
    return st.w if isinstance(st, State) else None


def value(st: State | tuple, dtype):
    """``w_k`` for the traces (zeros without wind)."""
    return st.w if isinstance(st, State) else jnp.zeros((3,), dtype)
