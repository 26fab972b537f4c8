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
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "used", "draw", "init", "advance", "update", "STAGE"]

NAME = "wind"


class State(NamedTuple):
    x: Any  # (5,) filter states of the last sample, x_k
    w: Any  # (3,) world-frame wind velocity w_k (m/s, z down)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), 5, N)`` (``None`` without
    wind)."""
    return threefry.normals(real.key_t, ks, dryden.N_STATES) if cfg.wind else None


def used(cfg: StepConfig) -> bool:
    return cfg.wind


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    dtype = sig.x.dtype
    return State(x=jnp.zeros((dryden.N_STATES,), dtype), w=jnp.zeros((3,), dtype)), sig


def advance(st: State, real, k, nt) -> State:
    """``x_k``, ``w_k`` from ``x_{k-1}`` and the sample's normals (stationary start at ``k = 0``)."""
    P = real.wind
    n = nt.astype(st.x.dtype)
    x = jnp.where(k == 0, dryden.init(P, n), P.Phi @ st.x + P.Gamma @ n)
    return State(x=x, w=dryden.output(P, x))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``w_k``, held over the plant's step (the rotor drag's airspeed)."""
    new = advance(st, ctx.real, ctx.k, ctx.draws[NAME])
    return new, sig._replace(wind=new.w)


STAGE = Stage(NAME, update)
