"""Rotor drag and bluff-body drag on the airspeed (pure functions; JAX, with a NumPy reference).

Frames (:mod:`lpvjax.design.model`): the translational state ``[u0, v0, w0] = x[6:9]`` is the **world-frame**
velocity (the derivative of the position, ``z`` down) and ``(psi, theta, phi) = x[3:6]`` the ZYX Euler angles,
so the body-to-world rotation is ``R = Rz(psi) Ry(theta) Rx(phi)`` (its third column is the thrust direction of
Eq. 3: ``du0/dt = -(c_phi c_psi s_theta + s_phi s_psi) u1 / m``).  The drag is computed on the airspeed
``v_rel = v - w`` (``w`` the world-frame wind velocity of :mod:`lpvjax.sim.blocks.wind`) and returned in the world
frame, where it adds to ``du0/dt, dv0/dt, dw0/dt`` like the plant's other accelerations::

    a_drag = -R diag(c_xy, c_xy, c_z) R^T v_rel  -  k_q |v_rel| v_rel           (m/s^2)

* rotor drag (blade flapping and induced drag) is proportional to the airspeed **in the rotor plane**: the body
  ``x-y`` components of ``v_rel``, hence the rotation to body axes, the coefficient ``c_xy`` (1/s, drag per unit
  mass; 0.2-0.45 1/s measured on small quadrotors, PX4 EKF2's ``EKF2_MCOEF`` default 0.15 1/s), and a separate
  axial coefficient ``c_z`` (1/s) for the body-z (inflow) component;
* the optional bluff-body term of the frame, ``k_q = rho C_d A / (2 m)`` (1/m; ``rho`` = 1.225 kg/m^3 at sea
  level), isotropic.

Consistency with the plant's linear ``drag`` field (kg/s, ``dv/dt -= (drag / m) v`` on the ground velocity,
:mod:`lpvjax.sim.plant`): with no wind, ``c_xy = c_z = drag / m`` and ``k_q = 0`` the two are the same term, since
``R diag(c, c, c) R^T = c I`` (tested).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

__all__ = [
    "DragCoefficients",
    "rotation",
    "drag_acceleration",
    "drag_term",
    "rotation_np",
    "drag_acceleration_np",
]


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
