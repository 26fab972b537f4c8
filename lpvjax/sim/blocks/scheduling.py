"""Scheduling (Eq. 47): the vertex weights ``rho(psi)`` and the blend of per-vertex products.

Stateless.  After a vertex collapse (:func:`lpvjax.sim.prepare.prepare_design`, ``h = 1``) there is nothing to
blend: the weights then only feed the traces (which keep the design's vertices).
"""

from __future__ import annotations

import jax.numpy as jnp

from ...design.lpv import scheduling
from ..prepare import SimDesign, StepConfig

__all__ = ["weights", "blend"]


def weights(cfg: StepConfig, D: SimDesign, psi):
    """``rho(psi)`` (Eq. 47) on the design's vertices."""
    return scheduling(psi, D.psi_vertices, cfg.sigma)


def blend(cfg: StepConfig, rho, o):
    """``sum_i rho_i o_i`` of per-vertex rows ``o (h, ...)`` (``o[0]`` when the vertices are collapsed)."""
    return o[0] if cfg.h == 1 else jnp.sum(rho[:, None] * o, axis=0)
