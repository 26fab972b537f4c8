"""The on-line supervisor (:mod:`lpvjax.sim.supervisor`): alarm hold, isolation, reconfiguration (bank) or
accommodation of the isolated sensor's bias.

With ``reconfigure = "off"`` the block carries no state and changes nothing: :func:`update` returns no
:class:`Feedback` and every other function is the identity.  Otherwise, at each sample it

1. subtracts the accommodated bias from the sensors, or replaces the isolated one by its IMU-driven estimate
   (:func:`correct`);
2. takes its mode transitions on the P-persistent residual norms (Eq. 35) and decides which estimate the
   controller (Eq. 9), the integrator (Eq. 8) and the input rotation read (:func:`update`, :class:`Feedback`);
3. after the loop's products, advances its model prediction ``x_dr`` (Eq. 4) and, when it accommodates,
   restarts the observers (Eq. 6-7, 34) from it (:func:`predict`).

Until the first alarm the nominal products are selected, not recomputed (bit-identical to ``"off"``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ..prepare import SimDesign, StepConfig
from ..residuals import persistent_values
from ..supervisor import (
    Supervisor,
    feedback_estimate,
    init_supervisor,
    nominal_loop,
    supervise,
)
from ..supervisor import predict as _predict
from . import observer

__all__ = ["State", "Params", "Feedback", "init", "correct", "holds", "update", "reads_sensor", "predict"]

#: The supervisor's state (:class:`lpvjax.sim.supervisor.Supervisor`).
State = Supervisor


class Params(NamedTuple):
    """Traced parameters of the supervisor."""

    c: Any  # (p,) operating thresholds
    directions: Any  # (p, p) fault directions V (lpvjax.design.directions)
    mu: Any  # (p,) fault-free onset mean (normalizes the on-line directional choice)
    sd: Any  # (p,) fault-free onset standard deviation


class Feedback(NamedTuple):
    """What the loop reads at this sample."""

    nominal: Any  # () bool: the main observer (else x_fb)
    decided: Any  # () bool: the decision was taken at this sample
    xhat: Any  # (n,) main observer's estimate x_hat = z + T2 y
    xfb: Any  # (n,) the estimate the controller reads


def _on(cfg: StepConfig) -> bool:
    return cfg.reconfigure != "off"


def init(cfg: StepConfig, xhat0, dtype) -> State | tuple:
    """Nominal mode, ``x_dr(0) = x_hat(0)``."""
    return init_supervisor(cfg.p, cfg.n, cfg.n_steps, xhat0, dtype) if _on(cfg) else ()


def correct(cfg: StepConfig, st: State | tuple, y, pred=None):
    """What the loop reads.  Accommodation: the sensors less the isolated sensor's estimated bias.  Replacement:
    while an alarm is held every sensor, after the decision the isolated one, replaced by ``pred (p,)``, its
    kinematic filter's predicted measurement (the IMU's dead reckoning)."""
    if not _on(cfg):
        return y
    if cfg.reconfigure == "replace":
        return jnp.where(_replaced(st), pred, y)
    return y - st.corr


def _replaced(st: State):
    """``(p,)`` bool: the sensors the replacement reads from the kinematic filters (mode 1: all; mode 3: the
    isolated one)."""
    one = jnp.arange(st.early.shape[0]) == st.iso
    return (st.mode == 1) | ((st.mode == 3) & one)


def holds(cfg: StepConfig, st: State | tuple, fb: Feedback | None):
    """Which kinematic filters skip their measurement update at this sample (a bool, or ``(p,)`` bools): every
    one while the alarm is held and at the decision's sample, and with replacement the isolated sensor's from
    then on (``None``: the supervisor is off)."""
    if fb is None:
        return None
    held = (st.mode == 1) | fb.decided
    return held | _replaced(st) if cfg.reconfigure == "replace" else held


def update(
    cfg: StepConfig,
    D: SimDesign,
    st: State | tuple,
    P: Params | tuple,
    obs: observer.State,
    y,
    r,
    rbuf,
    k,
    t,
    active,
    k_early,
) -> tuple[State | tuple, Feedback | None]:
    """Mode transitions at sample ``k`` and the loop's :class:`Feedback` (``None`` when off)."""
    if not _on(cfg):
        return st, None
    xhat = observer.estimate(cfg, D, obs, y)
    # every member's full-state estimate: needed only to switch to one (bank), not to accommodate
    xbank = observer.bank_estimates(cfg, D, obs, y) if cfg.reconfigure == "bank" else None
    _, pr = persistent_values(rbuf, r, k)
    st, decided = supervise(
        st,
        pr,
        r,
        k,
        t,
        active,
        P.c,
        k_early,
        P.directions,
        P.mu,
        P.sd,
        y - st.xdr[jnp.asarray(cfg.sensor_idx)],
        cfg.reconfigure == "accommodate",
        cfg.reconfigure == "replace",
    )
    # replacement keeps the nominal loop: the sensors it cannot trust are replaced, not the estimate
    nominal = jnp.asarray(True) if cfg.reconfigure == "replace" else nominal_loop(st, decided)
    return st, Feedback(
        nominal=nominal, decided=decided, xhat=xhat, xfb=feedback_estimate(st, xhat, xbank, D.Pv, nominal)
    )


def reads_sensor(cfg: StepConfig, st: State | tuple, fb: Feedback | None, j: int):
    """Whether sensor ``j`` may be read by an auxiliary estimator (``None``: always): not while alarmed, nor after
    it was isolated."""
    if fb is None:
        return None
    return fb.nominal | ((st.mode == 2) & (st.iso != j))


def vertex_weights(cfg: StepConfig, rho):
    """The weights of the controller vertices ``D.K`` (one after a vertex collapse)."""
    return rho if cfg.h > 1 else jnp.ones((1,), rho.dtype)


def predict(
    cfg: StepConfig, D: SimDesign, st: State | tuple, fb: Feedback | None, mu, rho, y, obs: observer.State
) -> tuple[State | tuple, observer.State]:
    """Advance the model prediction ``x_dr`` (Eq. 4) with the applied ``mu~``; when accommodating, restart the
    observers from it at the sample of the decision, with the corrected sensors."""
    if fb is None or cfg.reconfigure == "replace":  # replacement never reads the model prediction
        return st, obs
    st = _predict(st, fb.xhat, fb.xfb, mu, vertex_weights(cfg, rho), D.Mdr, cfg.dt, cfg.h, cfg.n, fb.nominal)
    if cfg.reconfigure == "accommodate":
        obs = observer.State(s=jnp.where(fb.decided, observer.restart(D, st.xdr, y - st.corr).s, obs.s))
    return st, obs
