"""Sensors (Eq. 33): ``y_k = x_k[sensor_idx] + D_d d_k + n_k + b_k + D_f f(t_k)``.

The measured components of the plant state, the paper's disturbance on the sensors (:mod:`.disturbance`),
white noise ``n_k`` of traced per-sensor standard deviations (a static branch: off, nothing is drawn), an
additive sensor error ``b_k`` from an error model such as :mod:`.walk`, and the faults ``D_f f`` of
:mod:`lpvjax.sim.faults`.  The block's state is the value held by stuck-at faults (none without faults).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from .. import threefry
from ..faults import apply_faults
from ..prepare import SimDesign, StepConfig
from ..rng import draw_noise
from . import disturbance

__all__ = ["State", "Params", "draw", "measure", "init", "update"]


class State(NamedTuple):
    """Sensor state: the value each stuck-at fault slot holds."""

    stuck: Any  # (F,)


class Params(NamedTuple):
    """Traced parameters of the sensors."""

    noise_std: Any  # (p,) white sensor noise standard deviations


def draw(cfg: StepConfig, real, ks):
    """Standard normals of the white noise of samples ``ks`` of the batch ``real``: ``(len(ks), p, N)`` (``None``
    without noise)."""
    return threefry.normals(real.key_n, ks, cfg.p) if cfg.noise else None


def measure(
    cfg: StepConfig,
    D: SimDesign,
    P: Params,
    x,
    k,
    t,
    real,
    dist: disturbance.Disturbance,
    stuck,
    nz=None,
    error=None,
    faults: bool = True,
):
    """Eq. 33 at sample ``k``: ``(y, f_slots, stuck)``; ``nz``: the noise normals (``None``: drawn here),
    ``error``: an additive sensor error ``b_k`` (``None``: none), ``faults``: apply the fault slots."""
    dt = x.dtype
    y = x[jnp.asarray(cfg.sensor_idx)] + D.Dd * dist.sensors  # Eq. 33: C x + D_d d
    if cfg.noise:
        if nz is None:
            nz = draw_noise(real.key_n, k, cfg.p)
        y = y + P.noise_std.astype(dt) * nz.astype(dt)
    if error is not None:
        y = y + error
    if faults and cfg.n_faults:
        y, f, stuck = apply_faults(real.faults, k, t, y, stuck)  # D_f f (Eq. 33)
    else:
        f = jnp.zeros((0,), dt)
    return y, f, stuck


def init(
    cfg: StepConfig, D: SimDesign, P: Params, Pd: disturbance.Params, x0, real
) -> tuple[State | tuple, Any]:
    """``(state, y(0))``: stuck-at slots start at their sensor's fault-free value ``y(0)``."""
    dtp = x0.dtype
    k0, t0 = jnp.asarray(0, jnp.int32), jnp.asarray(0.0, dtp)
    dist = disturbance.sample(cfg, Pd, real, k0, None, dtp)
    y_clean, _, _ = measure(cfg, D, P, x0, k0, t0, real, dist, None, faults=False)
    if not cfg.n_faults:
        return (), y_clean
    onehot = (real.faults.sensor[:, None] == jnp.arange(cfg.p)[None, :]).astype(dtp)
    y0, _, stuck = measure(cfg, D, P, x0, k0, t0, real, dist, onehot @ y_clean)
    return State(stuck=stuck), y0


def update(
    cfg: StepConfig,
    D: SimDesign,
    st: State | tuple,
    P: Params,
    x,
    k,
    t,
    real,
    dist: disturbance.Disturbance,
    nz,
    error,
) -> tuple[Any, Any, State | tuple]:
    """``(y_k, f_k, state)`` of sample ``k``."""
    y, f, stuck = measure(cfg, D, P, x, k, t, real, dist, st.stuck if cfg.n_faults else None, nz, error)
    return y, f, (State(stuck=stuck) if cfg.n_faults else ())
