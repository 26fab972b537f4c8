"""The paper's disturbance ``d_k``: a held uniform in ``[-a, a]`` entering the sensors and the dynamics.

``d_k = a (2 u_k - 1)`` with ``u_k`` uniform, held ``hold`` samples (:mod:`lpvjax.sim.rng`); it enters the
sensors as ``D_d d`` (Eq. 33, :mod:`.sensors`) and the dynamics as ``R d`` (Eq. 3, :mod:`.plant`), each switched
by a traced 0/1 factor (scenario ``disturbance.on``).  Stateless.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ...choices import DisturbanceOn
from .. import threefry
from ..prepare import StepConfig
from ..rng import draw_uniform
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "Params", "Disturbance", "used", "params", "draw", "sample", "init", "update", "STAGE"]

NAME = "disturbance"


class Params(NamedTuple):
    """Traced parameters of the disturbance."""

    amplitude: Any  # () a
    on_sensors: Any  # () 1 or 0: d enters the sensors (D_d d)
    on_dynamics: Any  # () 1 or 0: d enters the dynamics (R d)


class Disturbance(NamedTuple):
    """``d_k`` and its two gated copies (the factors applied once, as the sensors and the plant read them)."""

    d: Any  # () d_k
    sensors: Any  # () on_sensors * d_k
    dynamics: Any  # () on_dynamics * d_k


def used(cfg: StepConfig) -> bool:
    return True


def params(plan) -> Params:
    """Amplitude and where ``d`` enters (scenario ``disturbance.on``)."""
    sc, dt_ = plan.scenario, np.dtype(plan.cfg.dtype)
    return Params(
        amplitude=dt_.type(sc.amplitude),
        on_sensors=dt_.type(sc.disturbance_on in (DisturbanceOn.BOTH, DisturbanceOn.SENSORS)),
        on_dynamics=dt_.type(sc.disturbance_on in (DisturbanceOn.BOTH, DisturbanceOn.DYNAMICS)),
    )


def draw(cfg: StepConfig, real, ks):
    """The uniforms ``u_k`` of samples ``ks`` of every realization of the batch ``real``: ``(len(ks), N)`` (drawn
    ahead per block of samples, :func:`lpvjax.sim.step.run_batch`)."""
    return threefry.uniforms(real.key_d, ks, cfg.hold)


def sample(cfg: StepConfig, P: Params, real, k, u01, dtype) -> Disturbance:
    """``d_k`` from the sample's uniform ``u01`` (``None``: drawn here, as at the initial sample)."""
    if u01 is None:
        u01 = draw_uniform(real.key_d, k, cfg.hold)
    d = (P.amplitude.astype(dtype) * (2.0 * u01.astype(dtype) - 1.0)).astype(dtype)
    return Disturbance(d=d, sensors=P.on_sensors.astype(dtype) * d, dynamics=P.on_dynamics.astype(dtype) * d)


def init(ctx: Ctx, sig: Signals) -> tuple[tuple, Signals]:
    """Stateless; ``d_0`` (drawn here) for the sensors' start."""
    return (), sig._replace(d=sample(ctx.cfg, ctx.P.disturbance, ctx.real, ctx.k, None, sig.x.dtype))


def update(ctx: Ctx, st: tuple, sig: Signals) -> tuple[tuple, Signals]:
    """``d_k`` from the sample's uniform."""
    return st, sig._replace(
        d=sample(ctx.cfg, ctx.P.disturbance, ctx.real, ctx.k, ctx.draws.get(NAME), sig.x.dtype)
    )


STAGE = Stage(NAME, update)
