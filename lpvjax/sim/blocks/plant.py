"""The plant: one RK4 step of the realization's Eq. 3 (:mod:`lpvjax.sim.plant`) with inputs held over the step.

``x_{k+1} = RK4(x_k, u_k, R d_k + sum of the disturbance models' accelerations)`` (``R = e1``: the paper's
``d`` on the dynamics, :mod:`.disturbance`; the gust, :mod:`.gust`; the rotor drag on the airspeed in the wind of
:mod:`.wind`, evaluated at every RK4 stage).  The state is the physical state (Eq. 1).  Its traced parameters
are the events' (thrust decay, mass step; ``()`` without events).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import events
from ..plant import plant_step
from ..prepare import StepConfig
from ..uncertainty import PLANT_FIELDS
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "used", "params", "init", "read", "update", "at_sample", "READ", "STAGE"]

NAME = "plant"


class State(NamedTuple):
    x: Any  # (12,) physical plant state (Eq. 1)


def used(cfg: StepConfig) -> bool:
    return True


def params(plan):
    """The events' parameters (:func:`lpvjax.sim.events.event_params`), ``()`` without events."""
    cfg, sc = plan.cfg, plan.scenario
    if not cfg.events:
        return ()
    return events.event_params(cfg.dt, sc.thrust_decay, sc.mass_step, np.dtype(cfg.dtype))


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``x(0)`` of the realization."""
    return State(x=ctx.real.x0), sig._replace(x=ctx.real.x0)


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The plant state ``x_k`` the sample's blocks read."""
    return st, sig._replace(x=st.x)


_MASS, _THRUST = PLANT_FIELDS.index("mass"), PLANT_FIELDS.index("k_thrust")


def at_sample(cfg: StepConfig, plant, P, k, t):
    """The realization's plant vector at sample ``k``: the events' mass step and thrust decay applied
    (:mod:`lpvjax.sim.events`); unchanged without events."""
    if not cfg.events:
        return plant
    return plant.at[_MASS].multiply(events.mass_factor(k, P)).at[_THRUST].multiply(events.thrust_factor(t, P))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """One RK4 step (Eq. 3) with ``u``, ``R d``, the gust's acceleration and, in a wind, the drag on the
    airspeed."""
    cfg = ctx.cfg
    extra = jnp.asarray(cfg.r_phys, st.x.dtype) * sig.d.dynamics  # R d (R = e1)
    if sig.gust is not None:  # the gust's acceleration on du/dt, dv/dt, dw/dt
        z = lambda n: jnp.zeros(n, st.x.dtype)  # noqa: E731
        extra = extra + jnp.concatenate([z(6), sig.gust, z(3)])
    plant = at_sample(cfg, ctx.real.plant, ctx.P.plant, ctx.k, ctx.t)
    x = plant_step(st.x, sig.u, cfg.dt, plant, cfg.params.g, extra, wind=sig.wind, rotor=ctx.real.rotor)
    return State(x=x), sig._replace(x_next=x)


READ = Stage(NAME, read)
STAGE = Stage(NAME, update)
