"""Wind gust (:mod:`lpvjax.sim.uncertainty`): a Gauss-Markov acceleration on ``du/dt, dv/dt, dw/dt`` (Eq. 3).

``a_0 = s_0 n_0``, ``a_k = phi a_{k-1} + q n_k`` with ``phi = exp(-dt / tau)``, ``q = sigma sqrt(1 - phi^2)``
and the stationary ``s_0 = sigma`` (traced); ``a_k`` is held over the plant's RK4 step (:mod:`.plant`).  Without
a gust in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from .. import threefry
from ..prepare import StepConfig

__all__ = ["State", "Params", "draw", "init", "update", "acceleration", "value"]


class State(NamedTuple):
    a: Any  # (3,) gust acceleration of the last sample, a_k


class Params(NamedTuple):
    phi: Any  # () exp(-dt / tau)
    q: Any  # (3,) innovation std sigma sqrt(1 - phi^2)
    s0: Any  # (3,) stationary std (a_0)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), 3, N)`` (``None`` without a
    gust)."""
    return threefry.normals(real.key_g, ks, 3) if cfg.gust else None


def init(cfg: StepConfig, dtype) -> State | tuple:
    return State(a=jnp.zeros((3,), dtype)) if cfg.gust else ()


def update(cfg: StepConfig, st: State | tuple, P: Params | tuple, k, ng) -> State | tuple:
    """``a_k`` from ``a_{k-1}`` and the sample's normals."""
    if not cfg.gust:
        return ()
    n = ng.astype(st.a.dtype)
    return State(a=jnp.where(k == 0, P.s0 * n, P.phi * st.a + P.q * n))


def acceleration(st: State | tuple):
    """The gust's term of the physical state derivative, ``[0_6; a_k; 0_3]`` (``None``: no gust)."""
    if not isinstance(st, State):
        return None
    z = lambda n: jnp.zeros(n, st.a.dtype)  # noqa: E731
    return jnp.concatenate([z(6), st.a, z(3)])


def value(st: State | tuple, dtype):
    """``a_k`` for the traces (zeros without a gust)."""
    return st.a if isinstance(st, State) else jnp.zeros((3,), dtype)
