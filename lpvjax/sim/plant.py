"""The simulated plant: Eq. 3 with one realization's parameters, actuator coefficients and drag, RK4.

The design's model (:func:`lpvjax.design.model.dynamics`) is the paper's nominal Eq. 3.  The plant a
realization flies has its own parameters (``plant``, :data:`lpvjax.sim.uncertainty.PLANT_FIELDS`, traced):

``xdot = f_p(x, k_T [u1, u2, u3], k_Q u4) - (drag / m) [0_6; u0; v0; w0; 0_3] + extra``

where ``f_p`` is Eq. 3 with the realization's mass, inertias and arm, ``k_T`` scales the rotor thrusts (the
total thrust and the roll/pitch torques, which are thrust differences times the arm), ``k_Q`` the yaw
(drag) torque, and ``extra`` is held over the step (``R d`` and the gust acceleration).  At the nominal
vector (Table 1, 1, 1, 0) this is Eq. 3 exactly.
"""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import jax.numpy as jnp

from ..design.model import QuadrotorParams, dynamics, rk4_step
from .aero import drag_term

__all__ = ["PlantArrays", "plant_dynamics", "plant_step"]


class PlantArrays(NamedTuple):
    """The attributes :func:`lpvjax.design.model.dynamics` reads, as traced scalars."""

    mass: Any
    Ix: Any
    Iy: Any
    Iz: Any
    arm: Any
    g: Any


def plant_dynamics(x, u, plant, g: float, wind=None, rotor=None):
    """Right-hand side of the realization's plant (module docstring); ``plant`` is the ``(8,)`` vector.

    With a world-frame ``wind`` (3,) and its :class:`~lpvjax.sim.aero.DragCoefficients` ``rotor``, the linear
    ``drag`` acts on the airspeed ``v - wind`` and the rotor drag of :func:`lpvjax.sim.aero.drag_term` is added
    (docs/disturbances.md); without, the plant is unchanged.
    """
    prm = PlantArrays(mass=plant[0], Ix=plant[1], Iy=plant[2], Iz=plant[3], arm=plant[4], g=g)
    coef = jnp.stack([plant[5], plant[5], plant[5], plant[6]])
    dx = dynamics(x, u * coef, cast(QuadrotorParams, prm))  # dynamics reads only the fields PlantArrays has
    v = x[6:9] if wind is None else x[6:9] - wind
    drag = (plant[7] / plant[0]) * v
    dx = dx - jnp.concatenate([jnp.zeros(6, x.dtype), drag, jnp.zeros(3, x.dtype)])
    if wind is None:
        return dx
    assert rotor is not None, "a wind needs the rotor drag coefficients"
    return dx + drag_term(x, wind, rotor)


def plant_step(x, u, dt: float, plant, g: float, extra=None, wind=None, rotor=None):
    """One RK4 step of :func:`plant_dynamics` with ``u``, ``extra`` and ``wind`` held (zero-order hold)."""
    return rk4_step(x, u, dt, plant, extra, rhs=lambda z, v, pv: plant_dynamics(z, v, pv, g, wind, rotor))
