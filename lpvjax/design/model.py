"""Nonlinear quadrotor model (paper Eq. 1-3, Table 1).

The model is written once in ``jax.numpy``; every function accepts NumPy
arrays too (and returns JAX arrays, which ``np.asarray`` converts).

State ordering (Eq. 1)::

    x = [x0, y0, z0, psi, theta, phi, u0, v0, w0, p, q, r]
         0   1   2   3    4      5    6   7   8   9  10 11

Input ordering (Eq. 2): ``u = [u1, u2, u3, u4]`` = total thrust, roll torque
input, pitch torque input, yaw torque.  The z axis points down, so hover
needs ``u1 = m g`` (paper-notes §2).  Typos of Eq. 3 fixed as in paper-notes §1: ``u2``
enters ``p`` as ``d/Ix``, ``u3`` enters ``q`` as ``d/Iy``, ``u4`` enters
``r`` as ``1/Iz``; the gyroscopic term of ``r`` is ``(Ix-Iy)/Iz p q``.
Aerodynamic forces and moments (``A_x`` ... ``A_r``) are zero: the paper's
disturbance enters through ``R d`` instead (Section 4).
"""

from __future__ import annotations

import jax.numpy as jnp

from .params import INPUT_NAMES, N_INPUTS, N_STATES, STATE_NAMES, QuadrotorParams

__all__ = ["STATE_NAMES", "INPUT_NAMES", "N_STATES", "N_INPUTS", "QuadrotorParams", "dynamics", "rk4_step"]


def dynamics(x, u, params: QuadrotorParams = QuadrotorParams()):
    """Right-hand side ``f(x) + sum_i g_i(x) u_i`` of Eq. 3.

    Parameters
    ----------
    x : array, shape (12,)
        State in the ordering of Eq. 1.
    u : array, shape (4,)
        Inputs ``[u1, u2, u3, u4]``.
    params : QuadrotorParams
        Table 1 parameters.

    Returns
    -------
    jax.Array, shape (12,)
        ``dx/dt``.
    """
    x = jnp.asarray(x)
    u = jnp.asarray(u)
    m, g = params.mass, params.g
    Ix, Iy, Iz, d = params.Ix, params.Iy, params.Iz, params.arm
    p, q, r = x[9], x[10], x[11]
    # The six sines/cosines, materialized once: XLA:CPU otherwise fuses sin/cos into the producer of
    # every state component, i.e. evaluates them up to 12 times per call. The product with the identity
    # is exact and is not fused into its consumers (measured: the vmapped RK4 step 2.3x faster;
    # lax.optimization_barrier is removed before fusion on CPU).
    ang = x[3:6]  # psi, theta, phi
    trig = jnp.concatenate([jnp.sin(ang), jnp.cos(ang)]) @ jnp.eye(6, dtype=ang.dtype)
    sps, sth, sph, cps, cth, cph = (trig[i] for i in range(6))
    u1 = u[0]
    return jnp.stack(
        [
            x[6],
            x[7],
            x[8],
            (q * sph + r * cph) / cth,  # psi dot
            q * cph - r * sph,  # theta dot
            p + (q * sph + r * cph) * sth / cth,  # phi dot
            -(cph * cps * sth + sph * sps) * u1 / m,  # g_{1,7}
            -(cph * sth * sps - cps * sph) * u1 / m,  # g_{1,8}
            g - cth * cph * u1 / m,  # g_{1,9} + g
            (Iy - Iz) / Ix * q * r + d / Ix * u[1],  # paper-notes §1
            (Iz - Ix) / Iy * p * r + d / Iy * u[2],
            (Ix - Iy) / Iz * p * q + u[3] / Iz,
        ]
    )


def rk4_step(x, u, dt, params: QuadrotorParams = QuadrotorParams(), extra=None, rhs=dynamics):
    """One classical Runge-Kutta step of ``dx/dt = rhs(x, u, params) + extra``.

    ``u`` and ``extra`` (an additive constant, e.g. ``R d``) are held over
    the step (zero-order hold, as a digital controller applies them).  ``rhs`` defaults to Eq. 3
    (:func:`dynamics`); the simulator passes its realization's plant (:mod:`lpvjax.sim.blocks.plant`).
    """

    def f(z):
        dz = rhs(z, u, params)
        return dz if extra is None else dz + extra

    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
