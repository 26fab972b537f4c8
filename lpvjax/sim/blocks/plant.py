"""The plant: one RK4 step of the realization's Eq. 3 (its parameters, rotor drag, events), inputs held.

``x_{k+1} = RK4(x_k, u_k, R d_k + sum of the disturbance models' accelerations)`` (``R = e1``: the paper's
``d`` on the dynamics, :mod:`.disturbance`; the gust, :mod:`.gust`; the rotor drag on the airspeed in the wind of
:mod:`.wind`, evaluated at every RK4 stage).  The state is the physical state (Eq. 1).

**The realization's plant.**  The design's model (:func:`lpvjax.design.model.dynamics`) is the paper's nominal
Eq. 3.  The plant a realization flies has its own parameters (:class:`PlantParams`, the columns of
:func:`lpvjax.sim.uncertainty.draw_plant`, traced):

``xdot = f_p(x, k_T [u1, u2, u3], k_Q u4) - (drag / m) [0_6; u0; v0; w0; 0_3] + extra``

where ``f_p`` is Eq. 3 with the realization's mass, inertias and arm, ``k_T`` scales the rotor thrusts (the
total thrust and the roll/pitch torques, which are thrust differences times the arm), ``k_Q`` the yaw
(drag) torque, and ``extra`` is held over the step (``R d`` and the gust acceleration).  At the nominal
parameters (Table 1, 1, 1, 0) this is Eq. 3 exactly.

**Rotor drag and bluff-body drag on the airspeed.**  Frames (:mod:`lpvjax.design.model`): the translational
state ``[u0, v0, w0] = x[6:9]`` is the **world-frame** velocity (the derivative of the position, ``z`` down) and
``(psi, theta, phi) = x[3:6]`` the ZYX Euler angles, so the body-to-world rotation is
``R = Rz(psi) Ry(theta) Rx(phi)`` (:func:`rotation`; its third column is the thrust direction of Eq. 3:
``du0/dt = -(c_phi c_psi s_theta + s_phi s_psi) u1 / m``).  In a wind, the drag is computed on the airspeed
``v_rel = v - w`` (``w`` the world-frame wind velocity of :mod:`.wind`) and returned in the world frame, where it
adds to ``du0/dt, dv0/dt, dw0/dt`` like the plant's other accelerations::

    a_drag = -R diag(c_xy, c_xy, c_z) R^T v_rel  -  k_q |v_rel| v_rel           (m/s^2)

* rotor drag (blade flapping and induced drag) is proportional to the airspeed **in the rotor plane**: the body
  ``x-y`` components of ``v_rel``, hence the rotation to body axes, the coefficient ``c_xy`` (1/s, drag per unit
  mass; 0.2-0.45 1/s measured on small quadrotors, PX4 EKF2's ``EKF2_MCOEF`` default 0.15 1/s), and a separate
  axial coefficient ``c_z`` (1/s) for the body-z (inflow) component;
* the optional bluff-body term of the frame, ``k_q = rho C_d A / (2 m)`` (1/m; ``rho`` = 1.225 kg/m^3 at sea
  level), isotropic.

In a wind the linear ``drag`` acts on the airspeed, ``-(drag / m) v_rel``; without a wind the plant is the one
above.  With no wind, ``c_xy = c_z = drag / m`` and ``k_q = 0`` the two drags are the same term, since
``R diag(c, c, c) R^T = c I`` (tested).

**Events** (non-fault; the block's traced parameters :class:`EventParams`, ``()`` without events; a sweep over
rates, times and sizes never recompiles):

* thrust decay, **linear**: ``k_T(t) = k_T0 max(1 - rate t, 0)`` (``rate`` in 1/s; ``k_T0`` the realization's
  ``k_thrust``).  A LiPo pack spends most of a flight on the flat middle of its discharge curve, where the
  voltage -- and with it the thrust a given command produces -- falls nearly linearly; over a flight much
  shorter than the pack's endurance an exponential ``exp(-rate t)`` is the same to first order.  The floor at 0
  keeps the coefficient physical for long horizons.
* mass step: ``m(t) = m0 (1 + delta)`` from the sample ``k_step = ceil(t_step / dt - 1e-6)`` on (sample indices
  as the fault onsets, :func:`lpvjax.sim.faults.onset_step`), ``delta > -1`` (a pick-up ``delta > 0``, a drop
  ``delta < 0``).  The payload is taken at the centre of gravity: the inertias are unchanged.  Both are held over
  the RK4 step of sample ``k`` (evaluated at ``t_k``), like the plant's other per-step inputs.

Scenario layout::

    [disturbance]
    thrust_decay = 0.002                       # 1/s
    mass_step = { time = 30.0, delta = 0.2 }   # s, relative change
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple, cast

import jax.numpy as jnp
import numpy as np
from numpy.typing import DTypeLike

from ...design.model import QuadrotorParams, dynamics, rk4_step
from ...errors import ConfigError
from ..faults import STEP_SLACK
from ..prepare import StepConfig
from ..uncertainty import PLANT_FIELDS
from .base import Ctx, Signals, Stage

__all__ = [
    "NAME",
    "State",
    "PlantParams",
    "DragCoefficients",
    "EventParams",
    "plant_dynamics",
    "plant_step",
    "rotation",
    "drag_acceleration",
    "drag_term",
    "rotation_np",
    "drag_acceleration_np",
    "parse_thrust_decay",
    "parse_mass_step",
    "event_params",
    "thrust_factor",
    "mass_factor",
    "thrust_factor_np",
    "mass_factor_np",
    "used",
    "params",
    "init",
    "read",
    "update",
    "at_sample",
    "READ",
    "STAGE",
]

NAME = "plant"


class PlantParams(NamedTuple):
    """One realization's plant parameters (the fields of :data:`lpvjax.sim.uncertainty.PLANT_FIELDS`, in its
    order): traced scalars in the step, one ``(n,)`` array per field for a batch (``vmap`` hands each
    realization its scalars)."""

    mass: Any  # kg
    Ix: Any  # kg m^2
    Iy: Any  # kg m^2
    Iz: Any  # kg m^2
    arm: Any  # m
    k_thrust: Any  # thrust coefficient (scales u1, u2, u3)
    k_torque: Any  # yaw-torque coefficient (scales u4)
    drag: Any  # kg/s, linear translational drag

    @classmethod
    def from_table(cls, table) -> PlantParams:
        """The named fields of a :func:`~lpvjax.sim.uncertainty.draw_plant` table: ``(n, 8)`` -> one ``(n,)``
        array per field, one row ``(8,)`` -> scalars."""
        return cls(**dict(zip(PLANT_FIELDS, np.asarray(table).T, strict=True)))


# ---- rotor drag and bluff-body drag


class DragCoefficients(NamedTuple):
    """Drag per unit mass of one realization (traced scalars; batched on the host)."""

    xy: Any  # () 1/s, rotor-plane coefficient c_xy
    z: Any  # () 1/s, axial coefficient c_z
    quad: Any  # () 1/m, bluff-body k_q = rho C_d A / (2 m)


def rotation(attitude):
    """Body-to-world rotation ``Rz(psi) Ry(theta) Rx(phi)`` of ``attitude = (psi, theta, phi)`` (``x[3:6]``)."""
    sps, sth, sph = jnp.sin(attitude[0]), jnp.sin(attitude[1]), jnp.sin(attitude[2])
    cps, cth, cph = jnp.cos(attitude[0]), jnp.cos(attitude[1]), jnp.cos(attitude[2])
    return jnp.stack(
        [
            jnp.stack([cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph]),
            jnp.stack([sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph]),
            jnp.stack([-sth, cth * sph, cth * cph]),
        ]
    )


def drag_acceleration(v_world, wind_world, attitude, coef: DragCoefficients):
    """World-frame drag acceleration ``(3,)`` (module docstring) of the world-frame velocity and wind."""
    R = rotation(attitude)
    v_rel = v_world - wind_world
    vb = R.T @ v_rel  # airspeed in body axes
    ab = -jnp.stack([coef.xy * vb[0], coef.xy * vb[1], coef.z * vb[2]])
    speed = jnp.sqrt(jnp.sum(v_rel * v_rel))
    return R @ ab - coef.quad * speed * v_rel


def drag_term(x, wind_world, coef: DragCoefficients):
    """The drag's term ``[0_6; a_drag; 0_3]`` of the physical state derivative (Eq. 1 order) at the state ``x``
    (for the plant's right-hand side: the drag depends on the state, so it is evaluated at every RK4 stage)."""
    a = drag_acceleration(x[6:9], wind_world, x[3:6], coef)
    z = lambda n: jnp.zeros(n, a.dtype)  # noqa: E731
    return jnp.concatenate([z(6), a, z(3)])


def rotation_np(attitude) -> np.ndarray:
    """NumPy :func:`rotation`, as the product of the three elementary rotations (the tests' reference)."""
    psi, th, ph = (float(a) for a in attitude)
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[np.cos(th), 0.0, np.sin(th)], [0.0, 1.0, 0.0], [-np.sin(th), 0.0, np.cos(th)]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(ph), -np.sin(ph)], [0.0, np.sin(ph), np.cos(ph)]])
    return Rz @ Ry @ Rx


def drag_acceleration_np(v_world, wind_world, attitude, coef: DragCoefficients) -> np.ndarray:
    """NumPy reference of :func:`drag_acceleration`."""
    R = rotation_np(attitude)
    v_rel = np.asarray(v_world, float) - np.asarray(wind_world, float)
    C = np.diag([float(coef.xy), float(coef.xy), float(coef.z)])
    return -R @ C @ R.T @ v_rel - float(coef.quad) * np.linalg.norm(v_rel) * v_rel


# ---- the realization's Eq. 3


class PlantArrays(NamedTuple):
    """The attributes :func:`lpvjax.design.model.dynamics` reads, as traced scalars."""

    mass: Any
    Ix: Any
    Iy: Any
    Iz: Any
    arm: Any
    g: Any


def plant_dynamics(x, u, plant: PlantParams, g: float, wind=None, rotor=None):
    """Right-hand side of the realization's plant (module docstring).

    With a world-frame ``wind`` (3,) and its :class:`DragCoefficients` ``rotor``, the linear
    ``drag`` acts on the airspeed ``v - wind`` and the rotor drag of :func:`drag_term` is added
    (docs/disturbances.md); without, the plant is unchanged.
    """
    prm = PlantArrays(mass=plant.mass, Ix=plant.Ix, Iy=plant.Iy, Iz=plant.Iz, arm=plant.arm, g=g)
    coef = jnp.stack([plant.k_thrust, plant.k_thrust, plant.k_thrust, plant.k_torque])
    dx = dynamics(x, u * coef, cast(QuadrotorParams, prm))  # dynamics reads only the fields PlantArrays has
    v = x[6:9] if wind is None else x[6:9] - wind
    drag = (plant.drag / plant.mass) * v
    dx = dx - jnp.concatenate([jnp.zeros(6, x.dtype), drag, jnp.zeros(3, x.dtype)])
    if wind is None:
        return dx
    assert rotor is not None, "a wind needs the rotor drag coefficients"
    return dx + drag_term(x, wind, rotor)


def plant_step(x, u, dt: float, plant: PlantParams, g: float, extra=None, wind=None, rotor=None):
    """One RK4 step of :func:`plant_dynamics` with ``u``, ``extra`` and ``wind`` held (zero-order hold)."""
    return rk4_step(
        x, u, dt, cast(Any, plant), extra, rhs=lambda z, v, pv: plant_dynamics(z, v, pv, g, wind, rotor)
    )


# ---- events: thrust decay and mass step


class EventParams(NamedTuple):
    """Traced parameters of the events (shared by a run's realizations, or batched)."""

    thrust_rate: Any  # () 1/s, k_T(t) = k_T0 max(1 - rate t, 0)
    mass_delta: Any  # () relative mass change
    k_mass: Any  # () int32, first sample of the new mass (a large value: never)


def _num(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{field} must be a finite number, got {v!r}")
    return float(v)


def parse_thrust_decay(v: Any, field: str = "scenario.disturbance.thrust_decay") -> float:
    """The decay rate (1/s, ``>= 0``)."""
    rate = _num(v, field)
    if rate < 0:
        raise ConfigError(f"{field} must be >= 0 (1/s: the thrust coefficient loses rate * t), got {rate}")
    return rate


def parse_mass_step(obj: Any, field: str = "scenario.disturbance.mass_step") -> tuple[float, float]:
    """``{time = s, delta = relative}`` -> ``(time, delta)``."""
    if not isinstance(obj, Mapping):
        raise ConfigError(f"{field} must be a table {{time = s, delta = relative change}}")
    bad = sorted(set(obj) - {"time", "delta"})
    if bad:
        raise ConfigError(f"{field}: unknown keys {bad}; allowed time, delta")
    if "time" not in obj or "delta" not in obj:
        raise ConfigError(f"{field} needs time (s) and delta (relative mass change, > -1)")
    t, delta = _num(obj["time"], f"{field}.time"), _num(obj["delta"], f"{field}.delta")
    if t < 0:
        raise ConfigError(f"{field}.time must be >= 0 s, got {t}")
    if delta <= -1:
        raise ConfigError(f"{field}.delta must be > -1 (the mass stays positive), got {delta}")
    return t, delta


def event_params(
    dt: float,
    thrust_rate: float = 0.0,
    mass_step: tuple[float, float] | None = None,
    dtype: DTypeLike = np.float64,
) -> EventParams:
    """The traced :class:`EventParams` (``mass_step``: ``(time, delta)`` or ``None``)."""
    if mass_step is None:
        k, delta = np.iinfo(np.int32).max, 0.0
    else:
        k, delta = int(math.ceil(mass_step[0] / dt - STEP_SLACK)), mass_step[1]
    return EventParams(
        thrust_rate=np.asarray(thrust_rate, dtype),
        mass_delta=np.asarray(delta, dtype),
        k_mass=np.asarray(k, np.int32),
    )


def thrust_factor(t, params: EventParams):
    """``k_T(t) / k_T0 = max(1 - rate t, 0)``."""
    return jnp.maximum(1.0 - params.thrust_rate * t, 0.0)


def mass_factor(k, params: EventParams):
    """``m(t_k) / m0 = 1 + delta [k >= k_step]``."""
    return 1.0 + params.mass_delta * (k >= params.k_mass).astype(jnp.asarray(params.mass_delta).dtype)


def thrust_factor_np(t: float, params: EventParams) -> float:
    """NumPy reference of :func:`thrust_factor`."""
    return max(1.0 - float(params.thrust_rate) * t, 0.0)


def mass_factor_np(k: int, params: EventParams) -> float:
    """NumPy reference of :func:`mass_factor`."""
    return 1.0 + float(params.mass_delta) * (1.0 if k >= int(params.k_mass) else 0.0)


# ---- the block


class State(NamedTuple):
    x: Any  # (12,) physical plant state (Eq. 1)


def used(cfg: StepConfig) -> bool:
    return True


def params(plan):
    """The events' parameters (:func:`event_params`), ``()`` without events."""
    cfg, sc = plan.cfg, plan.scenario
    if not cfg.events:
        return ()
    return event_params(cfg.dt, sc.thrust_decay, sc.mass_step, np.dtype(cfg.dtype))


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``x(0)`` of the realization."""
    return State(x=ctx.real.x0), sig._replace(x=ctx.real.x0)


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The plant state ``x_k`` the sample's blocks read."""
    return st, sig._replace(x=st.x)


def at_sample(cfg: StepConfig, plant: PlantParams, P, k, t) -> PlantParams:
    """The realization's plant at sample ``k``: the events' mass step and thrust decay applied; unchanged
    without events."""
    if not cfg.events:
        return plant
    return plant._replace(mass=plant.mass * mass_factor(k, P), k_thrust=plant.k_thrust * thrust_factor(t, P))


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
