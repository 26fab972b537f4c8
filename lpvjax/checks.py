"""Shared validators: each raises a one-line :class:`~lpvjax.errors.ConfigError` naming the field."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import ConfigError
from .limits import MAX_REALIZATIONS, MAX_SEED, N_REASON, SEED_REASON

__all__ = ["is_int", "check_int", "check_count", "check_seed", "sensor_index"]


def is_int(v: Any) -> bool:
    """An integer that is not a bool."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def check_int(v: Any, field: str, minimum: int = 1) -> int:
    """``v`` as an ``int`` if it is an integer ``>= minimum``, else a ConfigError naming ``field``."""
    if not is_int(v) or int(v) < minimum:
        raise ConfigError(f"{field}: must be an integer >= {minimum}, got {v!r}")
    return int(v)


def check_count(v: Any, field: str, minimum: int = 1) -> int:
    """A number of realizations: an integer in ``minimum .. 2**32`` (:data:`lpvjax.limits.MAX_REALIZATIONS`)."""
    v = check_int(v, field, minimum)
    if v > MAX_REALIZATIONS:
        raise ConfigError(f"{field}: at most 2**32 = {MAX_REALIZATIONS} realizations ({N_REASON}), got {v}")
    return v


def check_seed(v: Any, field: str, maximum: int = MAX_SEED) -> int:
    """A seed: an integer in ``0 .. maximum`` (default :data:`lpvjax.limits.MAX_SEED`, which leaves room for
    the seeds derived from it; the simulator itself takes up to :data:`lpvjax.limits.MAX_KEY_SEED`)."""
    v = check_int(v, field, 0)
    if v > maximum:
        top = "2**62 - 1" if maximum == MAX_SEED else "2**63 - 1"
        why = SEED_REASON if maximum == MAX_SEED else "JAX's random key takes a signed 64-bit seed"
        raise ConfigError(f"{field}: a seed is an integer in 0 .. {top} = {maximum} ({why}), got {v}")
    return v


def sensor_index(v: Any, sensors: Sequence[str], field: str) -> int:
    """0-based index of sensor ``v`` (a name such as ``"y"`` or an index) among the design's ``sensors``."""
    if isinstance(v, str):
        if v not in sensors:
            raise ConfigError(f"{field}: the design has no sensor {v!r} (sensors: {', '.join(sensors)})")
        return list(sensors).index(v)
    if not is_int(v):
        raise ConfigError(f"{field}: a sensor is a name ({', '.join(sensors)}) or a 0-based index, got {v!r}")
    i = int(v)
    if not 0 <= i < len(sensors):
        raise ConfigError(
            f"{field}: sensor index {i} does not exist (the design has {len(sensors)} sensors, 0-based)"
        )
    return i
