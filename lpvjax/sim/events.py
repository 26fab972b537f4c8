"""Non-fault plant events: a slow thrust decay (battery sag) and an in-flight mass step (payload).

Pure functions of the sample with traced parameters (a sweep over rates, times and sizes never recompiles):

* thrust decay, **linear**: ``k_T(t) = k_T0 max(1 - rate t, 0)`` (``rate`` in 1/s; ``k_T0`` the realization's
  ``k_thrust``).  A LiPo pack spends most of a flight on the flat middle of its discharge curve, where the
  voltage -- and with it the thrust a given command produces -- falls nearly linearly; over a flight much
  shorter than the pack's endurance an exponential ``exp(-rate t)`` is the same to first order.  The floor at 0
  keeps the coefficient physical for long horizons.
* mass step: ``m(t) = m0 (1 + delta)`` from the sample ``k_step = ceil(t_step / dt - 1e-6)`` on (sample indices
  as the fault onsets, :func:`lpvjax.sim.faults.onset_step`), ``delta > -1`` (a pick-up ``delta > 0``, a drop
  ``delta < 0``).  The payload is taken at the centre of gravity: the inertias are unchanged.  Both are held over
  the RK4 step of sample ``k`` (evaluated at ``t_k``), like the plant's other per-step inputs.

Scenario layout::

    [disturbance]
    thrust_decay = 0.002                       # 1/s
    mass_step = { time = 30.0, delta = 0.2 }   # s, relative change
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from numpy.typing import DTypeLike

from ..errors import ConfigError
from .faults import STEP_SLACK

__all__ = [
    "EventParams",
    "parse_thrust_decay",
    "parse_mass_step",
    "event_params",
    "thrust_factor",
    "mass_factor",
    "thrust_factor_np",
    "mass_factor_np",
]


class EventParams(NamedTuple):
    """Traced parameters of the events (shared by a run's realizations, or batched)."""

    thrust_rate: Any  # () 1/s, k_T(t) = k_T0 max(1 - rate t, 0)
    mass_delta: Any  # () relative mass change
    k_mass: Any  # () int32, first sample of the new mass (a large value: never)


def _num(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{field} must be a finite number, got {v!r}")
    return float(v)


def parse_thrust_decay(v: Any, field: str = "scenario.disturbance.thrust_decay") -> float:
    """The decay rate (1/s, ``>= 0``)."""
    rate = _num(v, field)
    if rate < 0:
        raise ConfigError(f"{field} must be >= 0 (1/s: the thrust coefficient loses rate * t), got {rate}")
    return rate


def parse_mass_step(obj: Any, field: str = "scenario.disturbance.mass_step") -> tuple[float, float]:
    """``{time = s, delta = relative}`` -> ``(time, delta)``."""
    if not isinstance(obj, Mapping):
        raise ConfigError(f"{field} must be a table {{time = s, delta = relative change}}")
    bad = sorted(set(obj) - {"time", "delta"})
    if bad:
        raise ConfigError(f"{field}: unknown keys {bad}; allowed time, delta")
    if "time" not in obj or "delta" not in obj:
        raise ConfigError(f"{field} needs time (s) and delta (relative mass change, > -1)")
    t, delta = _num(obj["time"], f"{field}.time"), _num(obj["delta"], f"{field}.delta")
    if t < 0:
        raise ConfigError(f"{field}.time must be >= 0 s, got {t}")
    if delta <= -1:
        raise ConfigError(f"{field}.delta must be > -1 (the mass stays positive), got {delta}")
    return t, delta


def event_params(
    dt: float,
    thrust_rate: float = 0.0,
    mass_step: tuple[float, float] | None = None,
    dtype: DTypeLike = np.float64,
) -> EventParams:
    """The traced :class:`EventParams` (``mass_step``: ``(time, delta)`` or ``None``)."""
    if mass_step is None:
        k, delta = np.iinfo(np.int32).max, 0.0
    else:
        k, delta = int(math.ceil(mass_step[0] / dt - STEP_SLACK)), mass_step[1]
    return EventParams(
        thrust_rate=np.asarray(thrust_rate, dtype),
        mass_delta=np.asarray(delta, dtype),
        k_mass=np.asarray(k, np.int32),
    )


def thrust_factor(t, params: EventParams):
    """``k_T(t) / k_T0 = max(1 - rate t, 0)``."""
    return jnp.maximum(1.0 - params.thrust_rate * t, 0.0)


def mass_factor(k, params: EventParams):
    """``m(t_k) / m0 = 1 + delta [k >= k_step]``."""
    return 1.0 + params.mass_delta * (k >= params.k_mass).astype(jnp.asarray(params.mass_delta).dtype)


def thrust_factor_np(t: float, params: EventParams) -> float:
    """NumPy reference of :func:`thrust_factor`."""
    return max(1.0 - float(params.thrust_rate) * t, 0.0)


def mass_factor_np(k: int, params: EventParams) -> float:
    """NumPy reference of :func:`mass_factor`."""
    return 1.0 + float(params.mass_delta) * (1.0 if k >= int(params.k_mass) else 0.0)
