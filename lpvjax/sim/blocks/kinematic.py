"""The IMU-driven kinematic residual generator (design ``residuals = "imu"``, :mod:`lpvjax.design.kinematic`).

One decoupled Kalman filter per sensor, block-diagonal in the state ``s`` (``[p, v, b]`` per position sensor,
``[psi, b_g]`` for yaw), driven by the measured IMU input ``u_m = [a_m, omega_m]`` of :mod:`.imu`::

    nu_k   = y_k - C s_k                          innovation (prior s_k)
    r^k    = W_k nu_{-k}                          member k: the whitened innovations of every sensor but k
    s_k^+  = s_k + K_k nu_k                       K_k the time-varying gains (the last one after the table)
    s_k+1  = A s_k^+ + B u_m,k,   then  b_k+1 <- dR_k b_k+1      (with x, y and z sensors)

The accelerometer's bias is a body-frame quantity: with the three position axes the world-frame bias estimate
``b = [b_x, b_y, b_z]`` turns with the estimated attitude, ``dR_k = R(att_hat_k+1) R(att_hat_k)^T`` (PX4 EKF2 and
ArduPilot EKF3 estimate it in body axes too); without them it stays a world-frame random walk.

The residual norms ``||r^k||`` take the place of the paper's bank residuals (Eq. 35) in the detector, the
isolation and the supervisor; the paper's bank keeps running for the supervisor's estimates.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ..prepare import SimDesign, StepConfig
from ..residuals import residual_norms

__all__ = ["State", "init", "predicted", "residuals", "update"]


class State(NamedTuple):
    s: Any  # (ns,) prior state of the filters at the sample


def init(cfg: StepConfig, D: SimDesign, xhat0, y0) -> State | tuple:
    """``s(0)``: the measured positions and yaw, the initial estimate's velocities, zero biases."""
    if cfg.residuals != "imu":
        return ()
    return State(s=y0 @ D.kin.S0y + xhat0 @ D.kin.S0x)


def predicted(cfg: StepConfig, D: SimDesign, st: State | tuple):
    """The filters' predicted measurements ``C s (p,)`` (the IMU's dead reckoning since the last update), or
    ``None`` without IMU-driven residuals."""
    return st.s @ D.kin.Ct if cfg.residuals == "imu" else None


def residuals(cfg: StepConfig, D: SimDesign, st: State, y):
    """Residual norms ``(p,)`` of every member and the innovation ``nu (p,)``."""
    nu = y - st.s @ D.kin.Ct
    return residual_norms((nu @ D.kin.W).reshape(cfg.p, cfg.p - 1)), nu


def update(cfg: StepConfig, D: SimDesign, st: State, nu, k, u_m, dR, hold=None) -> State:
    """Measurement update with ``nu`` and the gain of sample ``k`` (none where ``hold``: the supervisor holds an
    alarm), the prediction with ``u_m``, the bias turned by ``dR``."""
    if hold is not None:
        nu = jnp.where(hold, jnp.zeros_like(nu), nu)
    Kt = D.kin.Kt[jnp.minimum(k, D.kin.Kt.shape[0] - 1)]
    s = (st.s + nu @ Kt) @ D.kin.At + u_m @ D.kin.Bt
    b = s @ D.kin.Bsel
    return State(s=s + (b @ dR.T - b) @ D.kin.Bsel.T)
