"""Streaming evaluation (:mod:`lpvjax.sim.residuals`) and the realization's status.

At ``t_k``: the detector's statistic, the tracking error ``x[tracked] - w``, the tilt and the calibration
moments (residual norms, Eq. 35, and innovations) are folded into the accumulators over the pre, post and
early windows and, per threshold column, over the ``k_early`` samples from the column's first alarm; after the step the status becomes "diverged" (a position beyond :data:`DIVERGE_POSITION` or a
tilt of pi/2) or "nonfinite", and stays so.

With ``cfg.detectors`` (several detectors in one flight, :mod:`lpvjax.sim.multi`) the detector's accumulators
(``rbuf``, ``peaks``, ``alarms``) carry a leading detector axis ``D`` (the thresholds are ``(D, p, J)``, the
statistic ``(D, p)``) and their update is vmapped over it: each detector's are folded by the same arithmetic as in
a run of that detector alone.  The tracking, tilt and moments, the same for every detector, are folded once.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..prepare import StepConfig
from ..residuals import Accumulators, init_accumulators, update_accumulators, update_detection, update_flight
from .base import Ctx, Signals, Stage

__all__ = [
    "NAME",
    "STATUS",
    "DIVERGE_POSITION",
    "State",
    "Params",
    "used",
    "params",
    "init",
    "read",
    "record",
    "check",
    "READ",
    "RECORD",
    "CHECK",
]

NAME = "evaluation"

STATUS = ("ok", "diverged", "nonfinite")
#: A realization is "diverged" when a position exceeds this (m) or a tilt angle reaches pi/2.
DIVERGE_POSITION = 1e3


class State(NamedTuple):
    acc: Accumulators  # streaming evaluation (peaks, alarms, tracking, tilt, moments)
    status: Any  # () int32: 0 ok, 1 diverged, 2 nonfinite


class Params(NamedTuple):
    thresholds: Any  # (p, J) threshold grid; (D, p, J) with cfg.detectors
    k_start: Any  # () int32 first evaluated sample
    k_early: Any  # () int32 samples of the early window after the split (and after the first alarm)


def used(cfg: StepConfig) -> bool:
    return True


def params(plan) -> Params:
    """The threshold grid, the first evaluated sample and the early window's length in samples."""
    cfg = plan.cfg
    return Params(
        thresholds=plan.thresholds.astype(np.dtype(cfg.dtype)),
        k_start=np.int32(plan.k_start),
        k_early=np.int32(round(plan.options.early_window / cfg.dt)),
    )


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    cfg = ctx.cfg
    acc = init_accumulators(cfg.persistence, cfg.p, cfg.J, cfg.t, sig.x.dtype)
    if cfg.detectors:  # the detector's accumulators once per detector
        per = lambda a: jnp.broadcast_to(a, (len(cfg.detectors),) + a.shape)  # noqa: E731
        acc = acc._replace(
            rbuf=per(acc.rbuf),
            peaks=jax.tree_util.tree_map(per, acc.peaks),
            alarms=jax.tree_util.tree_map(per, acc.alarms),
        )
    return State(acc=acc, status=jnp.asarray(0, jnp.int32)), sig


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The persistence buffer at sample ``k`` (the supervisor's P-persistent values)."""
    return st, sig._replace(rbuf=st.acc.rbuf)


def record(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Fold sample ``k`` (statistic, plant state ``x_k``, reference ``w``) into the accumulators."""
    return _record(ctx.cfg, st, ctx.P.evaluation, ctx.k, ctx.t, ctx.real.k_split, ctx.w, sig), sig


def _record(cfg: StepConfig, st: State, P: Params, k, t, k_split, w, sig: Signals) -> State:
    x, stat, r, innov = sig.x, sig.stat, sig.r, sig.innov
    in_pre = (k >= P.k_start) & (k < k_split)
    in_post = k >= jnp.maximum(k_split, P.k_start)
    e = x[jnp.asarray(cfg.tracked_idx)] - w
    in_early = in_post & (k < k_split + P.k_early)
    tilt = jnp.maximum(jnp.abs(x[4]), jnp.abs(x[5]))
    if not cfg.detectors:
        acc = update_accumulators(
            st.acc,
            stat,
            e,
            k,
            t,
            in_pre,
            in_post,
            P.thresholds,
            cfg.dt,
            in_early,
            tilt,
            moments=(r, innov),
            k_early=P.k_early,
        )
        return st._replace(acc=acc)
    a = st.acc
    rbuf, peaks, alarms = (
        jax.vmap(  # over the detector axis of the detector's accumulators, stat and thresholds
            lambda rb, pk, al, s_, c: update_detection(
                rb, pk, al, s_, k, t, in_pre, in_post, c, cfg.dt, in_early, P.k_early
            )
        )(a.rbuf, a.peaks, a.alarms, stat, P.thresholds)
    )
    tracking, tl, mom = update_flight(a, e, in_pre, in_post, tilt, moments=(r, innov))
    return st._replace(
        acc=a._replace(rbuf=rbuf, peaks=peaks, alarms=alarms, tracking=tracking, tilt=tl, mom=mom)
    )


def check(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The status after the step from the new plant, observer and integrator states."""
    return status(st, sig.x_next, sig.s_next, sig.eps_next), sig


def status(st: State, x, *states) -> State:
    """The status after the step from the new plant state ``x`` and the other new states (all finite?)."""
    finite = jnp.all(jnp.isfinite(x))
    for v in states:
        finite = finite & jnp.all(jnp.isfinite(v))
    diverged = (jnp.max(jnp.abs(x[:3])) > DIVERGE_POSITION) | (jnp.max(jnp.abs(x[4:6])) >= 0.5 * math.pi)
    code = jnp.where(~finite, 2, jnp.where(diverged, 1, 0)).astype(jnp.int32)
    return st._replace(status=jnp.where(st.status == 0, code, st.status))


READ = Stage(NAME, read)
RECORD = Stage(NAME, record)
CHECK = Stage(NAME, check)
