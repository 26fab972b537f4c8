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

from ...choices import Residuals
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage, residual_norms

__all__ = [
    "NAME",
    "State",
    "used",
    "init",
    "predicted",
    "residuals",
    "update",
    "PREDICTED",
    "RESIDUALS",
    "STAGE",
]

NAME = "kinematic"


class State(NamedTuple):
    s: Any  # (ns,) prior state of the filters at the sample


def used(cfg: StepConfig) -> bool:
    return cfg.residuals == Residuals.IMU


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``s(0)``: the measured positions and yaw, the initial estimate's velocities, zero biases."""
    kin = ctx.D.kin
    return State(s=sig.y @ kin.S0y + ctx.start.xhat0 @ kin.S0x), sig


def predicted(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The filters' predicted measurements ``C s (p,)`` (the IMU's dead reckoning since the last update)."""
    return st, sig._replace(pred=st.s @ ctx.D.kin.Ct)


def residuals(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Every member's residual norm ``||W_k nu_{-k}||`` in place of Eq. 35's, and the innovation ``nu``."""
    nu = sig.y_res - sig.pred
    r = residual_norms((nu @ ctx.D.kin.W).reshape(ctx.cfg.p, ctx.cfg.p - 1))
    return st, sig._replace(r=r, nu=nu)


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Measurement update with ``nu`` and the gain of sample ``k`` (none where the supervisor holds), the
    prediction with the IMU input ``u_m``, the bias turned by ``dR``."""
    kin, nu, k = ctx.D.kin, sig.nu, ctx.k
    if sig.hold is not None:
        nu = jnp.where(sig.hold, jnp.zeros_like(nu), nu)
    Kt = kin.Kt[jnp.minimum(k, kin.Kt.shape[0] - 1)]
    s = (st.s + nu @ Kt) @ kin.At + sig.u_m @ kin.Bt
    b = s @ kin.Bsel
    return State(s=s + (b @ sig.dR.T - b) @ kin.Bsel.T), sig


PREDICTED = Stage(NAME, predicted)
RESIDUALS = Stage(NAME, residuals)
STAGE = Stage(NAME, update)
