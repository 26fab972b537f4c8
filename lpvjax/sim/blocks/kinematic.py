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

On the host, :func:`kinematic_design` arranges the design's filter
(:class:`~lpvjax.design.parts.KinematicFilterDesign`, synthesized by :mod:`lpvjax.design.kinematic`) at the run's
step into the row-convention matrices of :class:`KinematicDesign` (``SimDesign.kin``); the NumPy reference of the
block is :mod:`.kinematic_reference`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ...choices import Residuals
from ...design.file import as_design
from ...design.kinematic import channels, design_filter
from ...errors import DesignFileError
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage, residual_norms

__all__ = [
    "NAME",
    "KinematicDesign",
    "kinematic_design",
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


class KinematicDesign(NamedTuple):
    """The IMU-driven kinematic filters at the run's step (:mod:`lpvjax.design.kinematic`), row convention."""

    At: Any  # (ns, ns) A^T
    Bt: Any  # (4, ns) B^T: input [a_x, a_y, a_z, omega_psi] (measured)
    Ct: Any  # (ns, p) C^T: y_hat = s @ Ct
    Kt: Any  # (Kc, p, ns) time-varying gains K_k^T (the last one kept after Kc)
    W: Any  # (p, p (p-1)): nu @ W = every member's whitened residual vector r^k (flat)
    S0y: Any  # (p, ns) s(0) from y(0): the measured positions and yaw
    S0x: Any  # (12, ns) s(0) from x_hat(0): the velocities
    Bsel: Any  # (ns, 3): s @ Bsel = the world-frame bias [b_x, b_y, b_z] (zeros without all three axes)


def kinematic_design(design, dt: float, dtype: str = "float64") -> KinematicDesign:
    """The :class:`KinematicDesign` of a design with ``residuals = "imu"``: gains at ``dt``, the stored whitening."""
    d = as_design(design)
    kf = d.kinematic
    if kf is None:
        raise DesignFileError("the design has no kinematic filter (residuals 'imu'); re-run 'lpvjax design'")
    sidx = [int(v) for v in d.model.sensor_idx]
    F = design_filter(sidx, np.asarray(d.model.Dd)[:, 0], kf.r_phys, kf.figure_dict(), dt)
    W = np.asarray(kf.W, float)
    p, ns = len(sidx), F["A"].shape[0]
    Wf = np.zeros((p, p * (p - 1)))
    for k in range(p):
        keep = [j for j in range(p) if j != k]
        Wf[keep, k * (p - 1) : (k + 1) * (p - 1)] = W[k].T  # r^k = W_k nu_{-k}
    S0x, Bsel = np.zeros((12, ns)), np.zeros((ns, 3))
    for (off, kind, _), i in zip(channels(sidx), sidx):
        if kind == "axis":
            S0x[6 + i, off + 1] = 1.0  # v_hat(0) = the estimate's world velocity
            Bsel[off + 2, i] = 1.0
    if not set(range(3)) <= set(sidx):
        Bsel[:] = 0.0  # a body-frame bias needs the three axes
    cast = lambda v: np.asarray(v, np.dtype(dtype))  # noqa: E731
    return KinematicDesign(
        At=cast(F["A"].T),
        Bt=cast(F["B"].T),
        Ct=cast(F["C"].T),
        Kt=cast(np.transpose(F["K"], (0, 2, 1))),
        W=cast(Wf),
        S0y=cast(F["C"]),
        S0x=cast(S0x),
        Bsel=cast(Bsel),
    )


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
