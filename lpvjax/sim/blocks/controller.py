"""The controller: Eq. 9 with the input rotation and saturation, and the integrator of Eq. 8.

``mu~ = sum_j rho_j K_j [x_fb; eps]`` (Eq. 9; the per-vertex products come from :mod:`.observer`, or from the
supervisor's ``x_fb`` after an alarm), ``u = to_physical_input(u_eq + mu~, psi_u)`` with ``psi_u`` the measured
yaw, the main observer's ``psi_hat``, the yaw-channel observer's estimate or the true yaw (scenario option
``input_rotation``, paper-notes §23-24), optionally saturated (then ``mu~`` is the applied input).  The state is
the integrator ``eps' = w - y_t`` (Eq. 8, explicit Euler).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ...choices import InputRotation, IntegratorInit, StateFeedback
from ...design.lpv import scheduling as _rho
from ...design.lpv import to_design_input, to_design_state, to_physical_input
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage, blend, vertex_weights

__all__ = ["NAME", "State", "used", "init", "read", "command", "update", "READ", "COMMAND", "STAGE"]

NAME = "controller"


class State(NamedTuple):
    eps: Any  # (t,) integrator of Eq. 8


def used(cfg: StepConfig) -> bool:
    return True


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``eps(0) = 0``, or bumpless: ``eps(0) = -Kbar2^-1 Kbar1 x_fb(0)``, ``Kbar = sum_j rho_j(psi_m(0)) K_j``, so
    ``mu~(0) = 0`` (docs/interfaces.md)."""
    cfg, D, x0, y0 = ctx.cfg, ctx.D, sig.x, sig.y
    if cfg.integrator_init != IntegratorInit.BUMPLESS:
        return State(eps=jnp.zeros((cfg.t,), x0.dtype)), sig
    if cfg.h == 1:  # collapsed vertices
        Kb = D.K[0]
    else:
        rho0 = _rho(y0[cfg.psi_sensor], D.psi_vertices, cfg.sigma)
        Kb = jnp.sum(rho0[:, None, None] * D.K, axis=0)
    n = cfg.n
    if cfg.state_feedback == StateFeedback.TRUE:
        x_fb = to_design_state(x0, cfg.coordinates)
    else:
        x_fb = sig.s[:n] + ctx.start.T2 @ y0
    return State(eps=-jnp.linalg.solve(Kb[:, n:], Kb[:, :n] @ x_fb)), sig


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The integrator ``eps_k`` the products read (Eq. 9)."""
    return st, sig._replace(eps=st.eps)


def _rotation_yaw(cfg: StepConfig, sig: Signals):
    """The yaw ``psi_u`` of the input rotation (a static choice); after an alarm, the yaw of ``x_fb`` instead of
    one the yaw sensor feeds."""
    rot = cfg.input_rotation
    if rot == InputRotation.ESTIMATED:
        psi_u = sig.psi_hat
    elif rot == InputRotation.YAW_OBSERVER:
        psi_u = sig.psi_y
    elif rot == InputRotation.TRUE:  # idealized bound, attribution only
        psi_u = sig.x[3]
    else:
        psi_u = sig.psi_m
    fb = sig.fb
    if fb is not None and rot in (InputRotation.MEASURED, InputRotation.ESTIMATED):
        psi_u = jnp.where(fb.nominal, psi_u, fb.xfb[3])  # the yaw sensor is not trusted after an alarm
    return psi_u


def command(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``(u, mu~)``: Eq. 9 blended after the products (on the supervisor's ``x_fb`` after an alarm), rotated to
    the physical input, saturated."""
    cfg, D, fb = ctx.cfg, ctx.D, sig.fb
    psi_u = _rotation_yaw(cfg, sig)
    mu = blend(cfg, sig.rho, sig.mu_vertices)  # Eq. 9
    if fb is not None:  # Eq. 9 on the supervisor's x_fb
        Kb = jnp.sum(vertex_weights(cfg, sig.rho)[:, None, None] * D.K, axis=0)
        mu = jnp.where(fb.nominal, mu, Kb @ jnp.concatenate([fb.xfb, st.eps]))
    u = to_physical_input(D.u_eq + mu, psi_u, cfg.coordinates, cfg.params)
    if cfg.saturation is not None:
        lo, hi = (jnp.asarray(b, u.dtype) for b in cfg.saturation)
        u = jnp.clip(u, lo, hi)
        mu = to_design_input(u, psi_u, cfg.coordinates, cfg.params) - D.u_eq
    return st, sig._replace(psi_u=psi_u, u=u, mu=mu)


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Eq. 8: ``eps += dt (w - y_t)``, ``y_t`` the tracked outputs (of ``x_fb`` after an alarm)."""
    cfg, fb, y_t = ctx.cfg, sig.fb, sig.y_t
    if fb is not None:
        y_t = jnp.where(fb.nominal, y_t, fb.xfb[jnp.asarray(cfg.tracked_idx)])
    eps = st.eps + cfg.dt * (ctx.w - y_t)
    return State(eps=eps), sig._replace(eps_next=eps)


READ = Stage(NAME, read)
COMMAND = Stage(NAME, command)
STAGE = Stage(NAME, update)
