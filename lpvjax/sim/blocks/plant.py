"""The plant: one RK4 step of the realization's Eq. 3 (:mod:`lpvjax.sim.plant`) with inputs held over the step.

``x_{k+1} = RK4(x_k, u_k, R d_k + sum of the disturbance models' accelerations)`` (``R = e1``: the paper's
``d`` on the dynamics, :mod:`.disturbance`; the gust, :mod:`.gust`; the rotor drag on the airspeed in the wind of
:mod:`.wind`, evaluated at every RK4 stage).  The state is the physical state (Eq. 1).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from .. import events
from ..plant import plant_step
from ..prepare import StepConfig
from ..uncertainty import PLANT_FIELDS
from .disturbance import Disturbance

__all__ = ["State", "init", "update", "at_sample"]


class State(NamedTuple):
    x: Any  # (12,) physical plant state (Eq. 1)


def init(x0) -> State:
    return State(x=x0)


def update(
    cfg: StepConfig, st: State, u, plant, dist: Disturbance, *accelerations, wind=None, rotor=None
) -> State:
    """One RK4 step (Eq. 3) with ``u``, ``R d`` and the given accelerations (``None`` entries skipped); with a
    ``wind`` (:mod:`.wind`, held over the step) the drag acts on the airspeed, ``rotor`` its coefficients."""
    extra = jnp.asarray(cfg.r_phys, st.x.dtype) * dist.dynamics  # R d (R = e1)
    for a in accelerations:
        if a is not None:
            extra = extra + a
    return State(x=plant_step(st.x, u, cfg.dt, plant, cfg.params.g, extra, wind=wind, rotor=rotor))


_MASS, _THRUST = PLANT_FIELDS.index("mass"), PLANT_FIELDS.index("k_thrust")


def at_sample(cfg: StepConfig, plant, P, k, t):
    """The realization's plant vector at sample ``k``: the events' mass step and thrust decay applied
    (:mod:`lpvjax.sim.events`); unchanged without events."""
    if not cfg.events:
        return plant
    return plant.at[_MASS].multiply(events.mass_factor(k, P)).at[_THRUST].multiply(events.thrust_factor(t, P))
