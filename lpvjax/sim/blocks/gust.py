"""Wind gust (:mod:`lpvjax.sim.uncertainty`): a Gauss-Markov acceleration on ``du/dt, dv/dt, dw/dt`` (Eq. 3).

``a_0 = s_0 n_0``, ``a_k = phi a_{k-1} + q n_k`` with ``phi = exp(-dt / tau)``, ``q = sigma sqrt(1 - phi^2)``
and the stationary ``s_0 = sigma`` (traced); ``a_k`` is held over the plant's RK4 step (:mod:`.plant`).  Without
a gust in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import threefry
from ..prepare import StepConfig
from ..uncertainty import gust_coefficients
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "Params", "used", "params", "draw", "init", "advance", "update", "STAGE"]

NAME = "gust"


class State(NamedTuple):
    a: Any  # (3,) gust acceleration of the last sample, a_k


class Params(NamedTuple):
    phi: Any  # () exp(-dt / tau)
    q: Any  # (3,) innovation std sigma sqrt(1 - phi^2)
    s0: Any  # (3,) stationary std (a_0)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), 3, N)`` (``None`` without a
    gust)."""
    return threefry.normals(real.key_g, ks, 3) if cfg.gust else None


def used(cfg: StepConfig) -> bool:
    return cfg.gust


def params(plan) -> Params:
    """``phi``, ``q``, ``s_0`` of the scenario's gust at the run's step."""
    sc, dt_ = plan.scenario, np.dtype(plan.cfg.dtype)
    phi, q, s0 = gust_coefficients(sc.gust_std, sc.gust_tau, plan.cfg.dt)
    return Params(phi=dt_.type(phi), q=np.asarray(q, dt_), s0=np.asarray(s0, dt_))


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    return State(a=jnp.zeros((3,), sig.x.dtype)), sig


def advance(st: State, P: Params, k, ng) -> State:
    """``a_k`` from ``a_{k-1}`` and the sample's normals."""
    n = ng.astype(st.a.dtype)
    return State(a=jnp.where(k == 0, P.s0 * n, P.phi * st.a + P.q * n))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``a_k``, held over the plant's step."""
    new = advance(st, ctx.P.gust, ctx.k, ctx.draws[NAME])
    return new, sig._replace(gust=new.a)


STAGE = Stage(NAME, update)
