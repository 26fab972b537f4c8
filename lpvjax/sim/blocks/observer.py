"""Estimators of the paper's scheme: the main LPV observer (Eq. 6-7) and the GOS bank (Eq. 34), one state.

The state ``s = [z; zeta^0; ...; zeta^{p-1}]`` holds the main observer's ``z`` (estimate ``x_hat = z + T2 y``,
Eq. 7) and each bank member's ``zeta^k`` (``zeta_hat^k = zeta^k + T2^k y^k``).  One wide product
``[s; eps; y] @ M1`` gives every vertex's controller output (Eq. 9) and every residual vector
``r^k = W^k (y^k - C^k zeta_hat^k)`` (Eq. 34, norms Eq. 35): the controller's share is handed to
:mod:`.controller`.  Explicit Euler ``s += dt sum_i rho_i (N_i s + G_i mu~ + L_i y)`` (Eq. 6, 34) on the
prepared ``M2`` (:mod:`lpvjax.sim.prepare`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ...choices import EstimateInit, Layout, StateFeedback
from ...design.lpv import to_design_state
from ..prepare import SimDesign, StepConfig
from .base import Ctx, Signals, Stage, blend, residual_norms

__all__ = [
    "NAME",
    "State",
    "Init",
    "used",
    "init",
    "products",
    "update",
    "restart",
    "PRODUCTS",
    "STAGE",
]

NAME = "observer"


class State(NamedTuple):
    s: Any  # (n_obs,) observer states [z; zeta^0; ...; zeta^{p-1}]


class Init(NamedTuple):
    """The run's start: initial observer states ``s(0) = s_const - Sy @ y(0)`` (docs/interfaces.md; ``Sy`` and
    ``Smap`` of :class:`~lpvjax.sim.prepare.SimDesign`)."""

    s_const: Any  # (n_obs,) Smap xi_hat0
    T2: Any  # (n, p) main observer's T2 (x_hat(0) of the integrator and the supervisor)
    xhat0: Any  # (12,) physical initial estimate (its measured components replaced by y(0) if asked)


def used(cfg: StepConfig) -> bool:
    return True


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """``z(0) = xi_hat0 - T2 y(0)``, ``zeta^k(0) = Q_k^T xi_hat0 - T2^k y^k(0)`` (docs/interfaces.md)."""
    cfg, D, start, y0 = ctx.cfg, ctx.D, ctx.start, sig.y
    if cfg.estimate_init == EstimateInit.MEASURED:
        # a real start: the measured components of x_hat(0) from y(0) (paper-notes §21)
        xh0 = start.xhat0.at[jnp.asarray(cfg.sensor_idx)].set(y0)
        s = D.Smap @ to_design_state(xh0, cfg.coordinates) - D.Sy @ y0
    else:
        s = start.s_const - D.Sy @ y0
    return State(s=s), sig._replace(s=s)


def products(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``[s; eps; y (; xi)] @ M1`` (Eq. 9 per vertex, Eq. 34-35), ``[s; y] @ Mi`` (the innovation, Eq. 6-7), the
    main observer's yaw and the tracked outputs (Eq. 8); the true state ``x`` is read only by true state
    feedback."""
    cfg, D = ctx.cfg, ctx.D
    h, m, p = cfg.h, cfg.m, cfg.p
    s, y = st.s, sig.y
    if cfg.state_feedback == StateFeedback.TRUE:
        v1 = jnp.concatenate([s, sig.eps, y, to_design_state(sig.x, cfg.coordinates)])
    else:
        v1 = jnp.concatenate([s, sig.eps, y])
    o1 = v1 @ D.M1
    rvec = o1[h * m :].reshape(p, p - 1)  # Eq. 34
    sy = jnp.concatenate([s, y])
    return (
        st,
        sig._replace(
            s=s,
            mu_vertices=o1[: h * m].reshape(h, m),
            r=residual_norms(rvec),  # Eq. 35
            innov=sy @ D.Mi,  # y - C x_hat (Eq. 6-7)
            psi_hat=s[3] + D.T2psi @ y,
            xhat=s[: cfg.n] + y @ D.T2t,  # x_hat = z + T2 y (Eq. 7)
            xbank=(sy @ D.Mb).reshape(p, cfg.n),  # every member's Q_j zeta_hat_j
            y_t=sy @ D.Mt,  # measured, or estimated when not a sensor
        ),
    )


def restart(D: SimDesign, xi, y):
    """Every observer restarted at the design state ``xi``: ``z = xi - T2 y``, ``zeta^k = Q_k^T xi - T2^k y^k``."""
    return D.Smap @ xi - D.Sy @ y


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Explicit Euler of Eq. 6 and 34 with the applied design input ``mu~``; where the supervisor asks, the
    restart at its estimate instead."""
    cfg, D = ctx.cfg, ctx.D
    s, h, mu, y, rho = st.s, cfg.h, sig.mu, sig.y, sig.rho
    if cfg.layout == Layout.FUSED:
        sdot = blend(cfg, rho, (jnp.concatenate([s, mu, y]) @ D.M2).reshape(h, cfg.n_obs))
    else:
        parts, off = [], 0
        for B, dim in zip(D.M2, (cfg.n,) + cfg.bank_dims):
            vk = jnp.concatenate([s[off : off + dim], mu, y])
            parts.append(blend(cfg, rho, (vk @ B).reshape(h, dim)))
            off += dim
        sdot = jnp.concatenate(parts)
    s = s + cfg.dt * sdot
    if sig.restart is not None:
        at, xi, y_r = sig.restart
        s = jnp.where(at, restart(D, xi, y_r), s)
    return State(s=s), sig._replace(s_next=s)


PRODUCTS = Stage(NAME, products)
STAGE = Stage(NAME, update)
