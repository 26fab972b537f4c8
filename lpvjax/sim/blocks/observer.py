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

from ...design.lpv import to_design_state
from ..prepare import SimDesign, StepConfig
from ..residuals import residual_norms
from . import scheduling

__all__ = [
    "State",
    "Init",
    "Products",
    "init",
    "products",
    "estimate",
    "psi_estimate",
    "bank_estimates",
    "tracked_outputs",
    "update",
    "restart",
]


class State(NamedTuple):
    s: Any  # (n_obs,) observer states [z; zeta^0; ...; zeta^{p-1}]


class Init(NamedTuple):
    """Initial observer states ``s(0) = s_const - s_from_y @ y(0)`` (docs/interfaces.md)."""

    s_const: Any  # (n_obs,)
    s_from_y: Any  # (n_obs, p)
    T2: Any  # (n, p) main observer's T2 (bumpless integrator start)
    Smap: Any  # (n_obs, n) xi_hat0 -> s_const (estimate_init "measured")
    xhat0: Any  # (12,) physical initial estimate (its measured components replaced by y(0) if asked)


class Products(NamedTuple):
    """What one sample's products give the rest of the loop."""

    mu_vertices: Any  # (h, m) every vertex's controller output K_i [x_hat; eps] (Eq. 9, blended later)
    r: Any  # (p,) residual norms ||r^k|| (Eq. 35)
    innov: Any  # (p,) main observer's output error y - C x_hat (Eq. 6-7)


def init(cfg: StepConfig, D: SimDesign, init: Init, y0) -> State:
    """``z(0) = xi_hat0 - T2 y(0)``, ``zeta^k(0) = Q_k^T xi_hat0 - T2^k y^k(0)`` (docs/interfaces.md)."""
    if cfg.estimate_init == "measured":
        # a real start: the measured components of x_hat(0) from y(0) (paper-notes §21)
        xh0 = init.xhat0.at[jnp.asarray(cfg.sensor_idx)].set(y0)
        return State(s=init.Smap @ to_design_state(xh0, cfg.coordinates) - init.s_from_y @ y0)
    return State(s=init.s_const - init.s_from_y @ y0)


def products(cfg: StepConfig, D: SimDesign, st: State, eps, y, x) -> Products:
    """``[s; eps; y (; xi)] @ M1`` (Eq. 9 per vertex, Eq. 34) and ``[s; y] @ Mi`` (the innovation); ``x`` (the true
    physical state) is read only by true state feedback."""
    h, m, p = cfg.h, cfg.m, cfg.p
    s = st.s
    if cfg.state_feedback == "true":
        v1 = jnp.concatenate([s, eps, y, to_design_state(x, cfg.coordinates)])
    else:
        v1 = jnp.concatenate([s, eps, y])
    o1 = v1 @ D.M1
    rvec = o1[h * m :].reshape(p, p - 1)  # Eq. 34
    return Products(
        mu_vertices=o1[: h * m].reshape(h, m),
        r=residual_norms(rvec),  # Eq. 35
        innov=jnp.concatenate([s, y]) @ D.Mi,
    )  # y - C x_hat (Eq. 6-7)


def estimate(cfg: StepConfig, D: SimDesign, st: State, y):
    """The main observer's design-state estimate ``x_hat = z + T2 y`` (Eq. 7)."""
    return st.s[: cfg.n] + y @ D.T2t


def psi_estimate(D: SimDesign, st: State, y):
    """The main observer's yaw ``psi_hat = x_hat[3]``."""
    return st.s[3] + D.T2psi @ y


def bank_estimates(cfg: StepConfig, D: SimDesign, st: State, y):
    """Every member's full-state estimate ``Q_j zeta_hat_j`` (p, n)."""
    return (jnp.concatenate([st.s, y]) @ D.Mb).reshape(cfg.p, cfg.n)


def tracked_outputs(D: SimDesign, st: State, y):
    """The tracked outputs the integrator reads (Eq. 8): measured, or estimated when not a sensor."""
    return jnp.concatenate([st.s, y]) @ D.Mt


def update(cfg: StepConfig, D: SimDesign, st: State, mu, y, rho) -> State:
    """Explicit Euler of Eq. 6 and 34 with the applied design input ``mu~``."""
    s, h = st.s, cfg.h
    if cfg.layout == "fused":
        sdot = scheduling.blend(cfg, rho, (jnp.concatenate([s, mu, y]) @ D.M2).reshape(h, cfg.n_obs))
    else:
        parts, off = [], 0
        for B, dim in zip(D.M2, (cfg.n,) + cfg.bank_dims):
            vk = jnp.concatenate([s[off : off + dim], mu, y])
            parts.append(scheduling.blend(cfg, rho, (vk @ B).reshape(h, dim)))
            off += dim
        sdot = jnp.concatenate(parts)
    return State(s=s + cfg.dt * sdot)


def restart(D: SimDesign, xi, y) -> State:
    """Every observer restarted at the design state ``xi``: ``z = xi - T2 y``, ``zeta^k = Q_k^T xi - T2^k y^k``."""
    return State(s=D.Smap @ xi - D.Sy @ y)
