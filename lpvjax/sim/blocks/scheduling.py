"""Scheduling (Eq. 47): the vertex weights ``rho(psi)`` on the measured yaw, or on the yaw observer's estimate.

Stateless.  After a vertex collapse (:func:`lpvjax.sim.prepare.prepare_design`, ``h = 1``) there is nothing to
blend (:func:`lpvjax.sim.blocks.base.blend`): the weights then only feed the traces (which keep the design's
vertices).
"""

from __future__ import annotations

from ...design.lpv import scheduling
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "used", "init", "update", "STAGE"]

NAME = "scheduling"


def used(cfg: StepConfig) -> bool:
    return True


def init(ctx: Ctx, sig: Signals) -> tuple[tuple, Signals]:
    return (), sig


def update(ctx: Ctx, st: tuple, sig: Signals) -> tuple[tuple, Signals]:
    """``psi_m`` from the loop's sensors, ``rho(psi)`` (Eq. 47) on the yaw the loop schedules on."""
    psi_m = sig.y[ctx.cfg.psi_sensor]
    psi_y = psi_m if sig.psi_y is None else sig.psi_y
    rho = scheduling(psi_y, ctx.D.psi_vertices, ctx.cfg.sigma)
    return st, sig._replace(psi_m=psi_m, psi_y=psi_y, rho=rho)


STAGE = Stage(NAME, update)
