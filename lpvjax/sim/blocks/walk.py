"""Random-walk sensor error (:mod:`lpvjax.sim.uncertainty`): ``b_{k+1} = b_k + sigma_w sqrt(dt) n_k``, ``b_0 = 0``.

``b_k`` adds to the sensors (Eq. 33, :mod:`.sensors`); ``sigma_w`` (per sensor, per sqrt(s)) is traced.  Without
a random walk in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import threefry
from ..prepare import StepConfig
from ..uncertainty import sensor_levels
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "Params", "used", "params", "draw", "init", "update", "advance", "STAGE"]

NAME = "walk"


class State(NamedTuple):
    b: Any  # (p,) sensor error b_k


class Params(NamedTuple):
    std: Any  # (p,) sigma_w per sqrt(s)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), p, N)`` (``None`` without a
    random walk)."""
    return threefry.normals(real.key_w, ks, cfg.p) if cfg.walk else None


def used(cfg: StepConfig) -> bool:
    return cfg.walk


def params(plan) -> Params:
    std = sensor_levels(plan.scenario.walk_std, plan.sensors, "scenario.disturbance.walk_std")
    return Params(std=np.asarray(std, np.dtype(plan.cfg.dtype)))


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``b_0 = 0``."""
    return State(b=jnp.zeros((ctx.cfg.p,), sig.x.dtype)), sig


def advance(cfg: StepConfig, st: State, P: Params, nw) -> State:
    """``b_{k+1} = b_k + sigma_w sqrt(dt) n_k``."""
    return State(b=st.b + P.std * (math.sqrt(cfg.dt) * nw.astype(st.b.dtype)))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The sensor error ``b_k`` for the sensors, and ``b_{k+1}``."""
    return advance(ctx.cfg, st, ctx.P.walk, ctx.draws[NAME]), sig._replace(b=st.b)


STAGE = Stage(NAME, update)
