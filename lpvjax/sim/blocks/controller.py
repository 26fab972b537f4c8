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

from ...design.lpv import scheduling as _rho
from ...design.lpv import to_design_input, to_design_state, to_physical_input
from ..prepare import SimDesign, StepConfig
from . import observer, scheduling
from .supervisor import Feedback, vertex_weights

__all__ = ["State", "init", "rotation_yaw", "command", "update"]


class State(NamedTuple):
    eps: Any  # (t,) integrator of Eq. 8


def init(cfg: StepConfig, D: SimDesign, init: observer.Init, x0, y0, obs: observer.State) -> State:
    """``eps(0) = 0``, or bumpless: ``eps(0) = -Kbar2^-1 Kbar1 x_fb(0)``, ``Kbar = sum_j rho_j(psi_m(0)) K_j``, so
    ``mu~(0) = 0`` (docs/interfaces.md)."""
    if cfg.integrator_init != "bumpless":
        return State(eps=jnp.zeros((cfg.t,), x0.dtype))
    if cfg.h == 1:  # collapsed vertices
        Kb = D.K[0]
    else:
        rho0 = _rho(y0[cfg.psi_sensor], D.psi_vertices, cfg.sigma)
        Kb = jnp.sum(rho0[:, None, None] * D.K, axis=0)
    n = cfg.n
    x_fb = to_design_state(x0, cfg.coordinates) if cfg.state_feedback == "true" else obs.s[:n] + init.T2 @ y0
    return State(eps=-jnp.linalg.solve(Kb[:, n:], Kb[:, :n] @ x_fb))


def rotation_yaw(cfg: StepConfig, D: SimDesign, obs: observer.State, y, psi_m, psi_y, x, fb: Feedback | None):
    """The yaw ``psi_u`` of the input rotation (a static choice); after an alarm, the yaw of ``x_fb`` instead of
    one the yaw sensor feeds."""
    if cfg.input_rotation == "estimated":
        psi_u = observer.psi_estimate(D, obs, y)
    elif cfg.input_rotation == "yaw_observer":
        psi_u = psi_y
    elif cfg.input_rotation == "true":  # idealized bound, attribution only
        psi_u = x[3]
    else:
        psi_u = psi_m
    if fb is not None and cfg.input_rotation in ("measured", "estimated"):
        psi_u = jnp.where(fb.nominal, psi_u, fb.xfb[3])  # the yaw sensor is not trusted after an alarm
    return psi_u


def command(cfg: StepConfig, D: SimDesign, st: State, mu_vertices, rho, fb: Feedback | None, psi_u):
    """``(u, mu~)``: Eq. 9 blended after the products, rotated to the physical input, saturated."""
    mu = scheduling.blend(cfg, rho, mu_vertices)  # Eq. 9
    if fb is not None:  # Eq. 9 on the supervisor's x_fb
        Kb = jnp.sum(vertex_weights(cfg, rho)[:, None, None] * D.K, axis=0)
        mu = jnp.where(fb.nominal, mu, Kb @ jnp.concatenate([fb.xfb, st.eps]))
    u = to_physical_input(D.u_eq + mu, psi_u, cfg.coordinates, cfg.params)
    if cfg.saturation is not None:
        lo, hi = (jnp.asarray(b, u.dtype) for b in cfg.saturation)
        u = jnp.clip(u, lo, hi)
        mu = to_design_input(u, psi_u, cfg.coordinates, cfg.params) - D.u_eq
    return u, mu


def update(cfg: StepConfig, D: SimDesign, st: State, obs: observer.State, y, w, fb: Feedback | None) -> State:
    """Eq. 8: ``eps += dt (w - y_t)``, ``y_t`` the tracked outputs (of ``x_fb`` after an alarm)."""
    y_t = observer.tracked_outputs(D, obs, y)
    if fb is not None:
        y_t = jnp.where(fb.nominal, y_t, fb.xfb[jnp.asarray(cfg.tracked_idx)])
    return State(eps=st.eps + cfg.dt * (w - y_t))
