"""The yaw-channel observer (paper-notes §24): ``xi' = A xi + B u4 + L (psi_m - psi_hat)``, ``xi = [psi_hat, r_hat]``.

Used with ``input_rotation = "yaw_observer"``: its ``psi_hat`` schedules the loop (Eq. 47) and rotates the input
(:mod:`.controller`).  ``xi(0) = [psi_m(0), 0]``; explicit Euler.  The innovation can be gated off (the
supervisor does not let it read a yaw sensor it does not trust).  With another input rotation the block
carries no state and its estimate is the measured yaw.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ..prepare import SimDesign, StepConfig

__all__ = ["State", "init", "estimate", "update"]


class State(NamedTuple):
    xi: Any  # (2,) [psi_hat, r_hat]


def _used(cfg: StepConfig) -> bool:
    return cfg.input_rotation == "yaw_observer"


def init(cfg: StepConfig, y0) -> State | tuple:
    if not _used(cfg):
        return ()
    return State(
        xi=jnp.stack([y0[cfg.psi_sensor], jnp.zeros((), y0.dtype)])
    )  # psi_hat(0) = psi_m(0), r_hat(0) = 0


def estimate(cfg: StepConfig, st: State | tuple, psi_m):
    """``psi_hat`` (the measured yaw ``psi_m`` when the observer is not used)."""
    return st.xi[0] if _used(cfg) else psi_m


def update(cfg: StepConfig, D: SimDesign, st: State | tuple, psi_m, u4, reads=None) -> State | tuple:
    """Explicit Euler step; ``reads`` (bool, optional): whether the innovation reads the yaw sensor."""
    if not _used(cfg):
        return ()
    innov = psi_m - st.xi[0]
    if reads is not None:
        innov = jnp.where(reads, innov, 0.0)
    return State(xi=st.xi + cfg.dt * (D.yaw_A @ st.xi + D.yaw_B * u4 + D.yaw_L * innov))
