"""The yaw-channel observer (paper-notes §24): ``xi' = A xi + B u4 + L (psi_m - psi_hat)``, ``xi = [psi_hat, r_hat]``.

Used with ``input_rotation = "yaw_observer"``: its ``psi_hat`` schedules the loop (Eq. 47) and rotates the input
(:mod:`.controller`).  ``xi(0) = [psi_m(0), 0]``; explicit Euler.  The innovation is gated off where the
supervisor does not let it read a yaw sensor it does not trust (``sig.reads_psi``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ...choices import InputRotation
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage

__all__ = ["NAME", "State", "used", "init", "read", "advance", "update", "READ", "STAGE"]

NAME = "yaw"


class State(NamedTuple):
    xi: Any  # (2,) [psi_hat, r_hat]


def used(cfg: StepConfig) -> bool:
    return cfg.input_rotation == InputRotation.YAW_OBSERVER


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``psi_hat(0) = psi_m(0)``, ``r_hat(0) = 0``."""
    y0 = sig.y
    return State(xi=jnp.stack([y0[ctx.cfg.psi_sensor], jnp.zeros((), y0.dtype)])), sig


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``psi_hat``: the yaw the loop schedules on and rotates by."""
    return st, sig._replace(psi_y=st.xi[0])


def advance(cfg: StepConfig, D, st: State, psi_m, u4, reads=None) -> State:
    """Explicit Euler step; ``reads`` (bool, optional): whether the innovation reads the yaw sensor."""
    innov = psi_m - st.xi[0]
    if reads is not None:
        innov = jnp.where(reads, innov, 0.0)
    return State(xi=st.xi + cfg.dt * (D.yaw_A @ st.xi + D.yaw_B * u4 + D.yaw_L * innov))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Euler step with the applied yaw input ``u4`` and the measured yaw, gated by the supervisor."""
    return advance(ctx.cfg, ctx.D, st, sig.psi_m, sig.u[3], sig.reads_psi), sig


READ = Stage(NAME, read)
STAGE = Stage(NAME, update)
