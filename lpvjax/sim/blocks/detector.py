"""Detector statistics (:mod:`lpvjax.sim.detectors`): the GOS residual norms (Eq. 35), the innovation, CUSUM.

The detector is a traced choice (``code``): every statistic is computed and one selected, so one compiled
simulator serves every detector.  The state is the CUSUM's ``g_{k-1}`` (carried for every detector for that
reason).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ..detectors import statistic
from ..prepare import StepConfig

__all__ = ["State", "Params", "init", "update"]


class State(NamedTuple):
    cus: Any            # (p,) CUSUM state g_{k-1}


class Params(NamedTuple):
    code: Any           # () int32 detector (index in lpvjax.sim.detectors.DETECTORS; traced)
    mu: Any             # (p,) fault-free mean of the residual norms (cusum)
    scale: Any          # (p,) 1 / fault-free std (cusum) or 1 / innovation RMS (innovation)
    drift: Any          # () CUSUM drift


def init(cfg: StepConfig, dtype) -> State:
    return State(cus=jnp.zeros((cfg.p,), dtype))


def update(st: State, P: Params, r, innov, active) -> tuple[Any, State]:
    """``(statistic, state)`` of one sample; ``active``: the sample is evaluated (CUSUM is 0 before)."""
    stat, cus = statistic(P.code, r, innov, st.cus, active, P.mu, P.scale, P.drift)
    return stat, State(cus=cus)
