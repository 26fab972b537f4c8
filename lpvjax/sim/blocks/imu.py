"""The IMU the kinematic residual generator reads (:mod:`lpvjax.sim.imu`): accelerometer and gyro with white noise
and random-walk bias, rotated to the world frame by an *estimated* attitude.

Truth over the sample ``k`` (the plant's RK4 step from ``x_k`` to ``x_{k+1}``)::

    a_k = (v_{k+1} - v_k) / dt            world acceleration (the IMU's delta velocity), v = [u0, v0, w0]
    f_k = R(att_k)^T (a_k - g e3)         specific force, body axes (lpvjax.sim.imu.specific_force)

Measured (:func:`lpvjax.sim.imu.update`: ``f_m = f_k + b_a + N_a / sqrt(dt) n``), then rotated by the estimated
attitude ``att_hat = att_k + e_k``, ``e_k`` a first-order Gauss-Markov attitude error per angle (std ``sigma``,
correlation time ``tau``: what the vehicle's attitude estimator leaves; stationary from the start)::

    a_m = R(att_hat) f_m + g e3,   omega_m = (psi_{k+1} - psi_k) / dt + (gyro z error)

(the gyro's yaw rate with the small-angle map of the z gyro's error).  ``a_m - a_k`` is then the rotated
accelerometer error plus ``(R(att_hat) R(att)^T - I)(a_k - g e3)``, about ``g e`` horizontally at hover.  Streams
:data:`lpvjax.sim.rng.IMU` (12 normals per sample, the six turn-on normals from the key itself, as
:func:`lpvjax.sim.imu.imu_normals`) and :data:`lpvjax.sim.rng.TILT` (3 per sample, 3 from the key).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...choices import Residuals
from .. import imu as imu_model
from .. import threefry
from ..aero import rotation
from ..prepare import StepConfig
from ..scenario_parts import parse_imu_table
from ..uncertainty import gust_coefficients
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "Params", "used", "params", "draw", "init", "measure", "update", "STAGE"]

NAME = "imu"


class State(NamedTuple):
    bias: Any  # (6,) accelerometer then gyro bias b_k
    tilt: Any  # (3,) attitude-estimate error e_k (psi, theta, phi order of x[3:6])
    R_hat: Any  # (3, 3) R(att_k + e_k): made at the previous sample for dR, carried (6 trig. fewer)


class Params(NamedTuple):
    imu: Any  # lpvjax.sim.imu.ImuParams (traced levels)
    phi: Any  # () exp(-dt / tau) of the attitude error
    q: Any  # (3,) its innovation std sigma sqrt(1 - phi^2)
    s0: Any  # (3,) its stationary std


def used(cfg: StepConfig) -> bool:
    return cfg.residuals == Residuals.IMU


def params(plan) -> Params:
    """The IMU's traced levels: the scenario's ``[imu]`` table, or the ``px4_sitl`` preset."""
    cfg, sc = plan.cfg, plan.scenario
    table = dict(sc.imu if sc.imu is not None else parse_imu_table({}))
    dt_ = np.dtype(cfg.dtype)
    phi, q, s0 = gust_coefficients((table["tilt_std"],) * 3, table["tilt_tau"], cfg.dt)
    return Params(
        imu=imu_model.imu_params(table, cfg.dt, dt_),
        phi=dt_.type(phi),
        q=np.asarray(q, dt_),
        s0=np.asarray(s0, dt_),
    )


def draw(cfg: StepConfig, real, ks):
    """Normals of samples ``ks`` of the batch ``real``: ``(len(ks), 12, N)`` IMU and ``(len(ks), 3, N)`` attitude
    error."""
    return threefry.normals(real.key_i, ks, 2 * imu_model.N_CHANNELS), threefry.normals(real.key_a, ks, 3)


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """Turn-on biases and the stationary attitude error at ``k = 0``."""
    P, real, x0 = ctx.P.imu, ctx.real, sig.x
    dtype = x0.dtype
    n0 = jax.random.normal(real.key_i, (imu_model.N_CHANNELS,), dtype=jnp.float32).astype(dtype)
    e0 = jax.random.normal(real.key_a, (3,), dtype=jnp.float32).astype(dtype)
    tilt = P.s0 * e0
    return State(bias=imu_model.init(P.imu, n0), tilt=tilt, R_hat=rotation(x0[3:6] + tilt)), sig


def measure(cfg: StepConfig, st: State, P: Params, x, x_next, nimu) -> tuple[State, Any, Any]:
    """The next IMU state, the measured input ``[a_m (3,), omega_m]`` of the kinematic filters and the estimated
    attitude's change ``dR = R(att_hat_{k+1}) R(att_hat_k)^T`` (the filters carry the accelerometer bias in body
    axes: its world-frame estimate turns with the vehicle)."""
    n_k, n_e = nimu
    dt = cfg.dt
    dtp = x.dtype
    a = (x_next[6:9] - x[6:9]) / dt
    f_b = imu_model.specific_force(a, x[3:6], cfg.params.g)
    bias, y = imu_model.update(P.imu, st.bias, f_b, x[9:12], n_k)
    g3 = jnp.stack([0.0, 0.0, cfg.params.g]).astype(dtp)
    R_hat = st.R_hat  # rotation(x[3:6] + st.tilt)
    a_m = R_hat @ y[:3] + g3
    w_m = (x_next[3] - x[3]) / dt + (y[5] - x[11])
    tilt = P.phi * st.tilt + P.q * n_e.astype(dtp)
    R_next = rotation(x_next[3:6] + tilt)
    dR = R_next @ R_hat.T
    return State(bias=bias, tilt=tilt, R_hat=R_next), jnp.concatenate([a_m, w_m[None]]), dR


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The IMU over the plant's step ``x_k -> x_{k+1}``: the kinematic filters' input and attitude change."""
    new, u_m, dR = measure(ctx.cfg, st, ctx.P.imu, sig.x, sig.x_next, ctx.draws[NAME])
    return new, sig._replace(u_m=u_m, dR=dR)


STAGE = Stage(NAME, update)
