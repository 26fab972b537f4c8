"""Detector statistics (:mod:`lpvjax.sim.detectors`): the GOS residual norms (Eq. 35), the innovation, CUSUM.

By default the detector is a traced choice (``code``): every statistic is computed and one selected, so one
compiled simulator serves every detector.  The state is the CUSUM's ``g_{k-1}`` (carried for every detector for
that reason).

With ``cfg.detectors`` (a static tuple of codes, :mod:`lpvjax.sim.multi`) the block computes the statistic of each
of those detectors, with a leading detector axis ``D`` on the state, the calibration and the statistic: each
row is the same arithmetic as a run of that detector alone, so its bits are the same.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..detectors import DETECTORS, statistic
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "Params", "used", "params", "init", "update", "STAGE"]

NAME = "detector"


class State(NamedTuple):
    cus: Any  # (p,) CUSUM state g_{k-1}; (D, p) with cfg.detectors


class Params(NamedTuple):
    code: Any  # () int32 detector (index in lpvjax.sim.detectors.DETECTORS; traced); (D,) with cfg.detectors
    mu: Any  # (p,) fault-free mean of the residual norms (cusum); (D, p) with cfg.detectors
    scale: Any  # (p,) 1 / fault-free std (cusum) or 1 / innovation RMS (innovation); (D, p) likewise
    drift: Any  # () CUSUM drift


def used(cfg: StepConfig) -> bool:
    return True


def params(plan) -> Params:
    """The detector's code (traced), its calibration and the CUSUM drift."""
    cfg, dt_ = plan.cfg, np.dtype(plan.cfg.dtype)
    mu, scale = plan.detector_cal if plan.detector_cal is not None else (np.zeros(cfg.p), np.ones(cfg.p))
    if cfg.detectors:
        code = np.asarray(cfg.detectors, np.int32)
    else:
        code = np.int32(DETECTORS.index(plan.options.detector))
    return Params(
        code=code,
        mu=np.asarray(mu, dt_),
        scale=np.asarray(scale, dt_),
        drift=dt_.type(plan.options.cusum_drift),
    )


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    cfg = ctx.cfg
    shape = (len(cfg.detectors), cfg.p) if cfg.detectors else (cfg.p,)
    return State(cus=jnp.zeros(shape, sig.x.dtype)), sig


def statistics(st: State, P: Params, r, innov, active, detectors: tuple[int, ...] = ()) -> tuple[Any, State]:
    """``(statistic, state)`` of one sample; ``active``: the sample is evaluated (CUSUM is 0 before).

    With ``detectors`` (``cfg.detectors``) the statistic is ``(D, p)``, one row per detector (its code static:
    the row is :func:`~lpvjax.sim.detectors.statistic` of that code, as the single-detector step computes it).
    """
    if not detectors:
        stat, cus = statistic(P.code, r, innov, st.cus, active, P.mu, P.scale, P.drift)
        return stat, State(cus=cus)
    rows = [
        statistic(jnp.int32(c), r, innov, st.cus[d], active, P.mu[d], P.scale[d], P.drift)
        for d, c in enumerate(detectors)
    ]
    return jnp.stack([s for s, _ in rows]), State(cus=jnp.stack([c for _, c in rows]))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The statistic the evaluation scores, from the residual norms and the innovation."""
    stat, new = statistics(st, ctx.P.detector, sig.r, sig.innov, ctx.active, ctx.cfg.detectors)
    return new, sig._replace(stat=stat)


STAGE = Stage(NAME, update)
