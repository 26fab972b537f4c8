"""Random-walk sensor error (:mod:`lpvjax.sim.uncertainty`): ``b_{k+1} = b_k + sigma_w sqrt(dt) n_k``, ``b_0 = 0``.

``b_k`` adds to the sensors (Eq. 33, :mod:`.sensors`); ``sigma_w`` (per sensor, per sqrt(s)) is traced.  Without
a random walk in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp

from .. import threefry
from ..prepare import StepConfig

__all__ = ["State", "Params", "draw", "init", "error", "update"]


class State(NamedTuple):
    b: Any  # (p,) sensor error b_k


class Params(NamedTuple):
    std: Any  # (p,) sigma_w per sqrt(s)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), p, N)`` (``None`` without a
    random walk)."""
    return threefry.normals(real.key_w, ks, cfg.p) if cfg.walk else None


def init(cfg: StepConfig, dtype) -> State | tuple:
    return State(b=jnp.zeros((cfg.p,), dtype)) if cfg.walk else ()


def error(st: State | tuple):
    """The sensor error ``b_k`` (``None``: no random walk)."""
    return st.b if isinstance(st, State) else None


def update(cfg: StepConfig, st: State | tuple, P: Params | tuple, nw) -> State | tuple:
    if not cfg.walk:
        return ()
    return State(b=st.b + P.std * (math.sqrt(cfg.dt) * nw.astype(st.b.dtype)))
