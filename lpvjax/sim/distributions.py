"""Value forms of a scenario's fault fields: fixed, uniform, log-uniform, choice, by fault type, any sensor.

Parsed once from the TOML/dict layout (:func:`parse_dist`, errors name the field) and drawn per realization
from that realization's own uniforms (:func:`draw`), so draws do not depend on chunking.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from .faults import FAULT_CODE, FAULT_TYPES

__all__ = ["Dist", "number", "parse_dist", "draw"]


@dataclasses.dataclass(frozen=True)
class Dist:
    """A fixed or random value of one fault field (see the module docstring)."""

    kind: str  # "fixed" | "uniform" | "loguniform" | "choice" | "by_type" | "any"
    value: Any = None  # fixed value, (lo, hi), tuple of options, or {type: Dist}

    def to_obj(self) -> Any:
        if self.kind == "fixed":
            return self.value
        if self.kind == "any":
            return "any"
        if self.kind == "by_type":
            return {k: v.to_obj() for k, v in self.value.items()}
        return {self.kind: list(self.value)}

    @property
    def random(self) -> bool:
        if self.kind == "by_type":
            return any(v.random for v in self.value.values())
        return self.kind in ("uniform", "loguniform", "choice", "any")


def number(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{field} must be a number, got {v!r}")
    return float(v)


def parse_dist(obj: Any, field: str, fname: str) -> Dist:
    """Parse one fault field value into a :class:`Dist` (errors name ``field``)."""
    numeric = fname not in ("type", "sensor")
    if isinstance(obj, Mapping):
        keys = set(obj)
        if keys <= set(FAULT_TYPES) and keys and fname != "type":
            return Dist("by_type", {k: parse_dist(v, f"{field}.{k}", fname) for k, v in obj.items()})
        if len(obj) != 1:
            raise ConfigError(
                f"{field}: expected a value or one of {{uniform = [lo, hi]}}, {{loguniform = [lo, hi]}}, "
                f"{{choice = [...]}}, got {dict(obj)!r}"
            )
        ((kind, val),) = obj.items()
        if kind in ("uniform", "loguniform"):
            if not numeric:
                raise ConfigError(f"{field}: {kind} needs a numeric field; use choice for {fname}")
            if not (isinstance(val, Sequence) and len(val) == 2):
                raise ConfigError(f"{field}.{kind} must be [lo, hi], got {val!r}")
            lo, hi = number(val[0], f"{field}.{kind}[0]"), number(val[1], f"{field}.{kind}[1]")
            if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
                raise ConfigError(f"{field}.{kind} must be finite with lo <= hi, got [{lo}, {hi}]")
            if kind == "loguniform" and lo <= 0:
                raise ConfigError(f"{field}.loguniform needs lo > 0, got {lo}")
            return Dist(kind, (lo, hi))
        if kind == "choice":
            if not (isinstance(val, Sequence) and not isinstance(val, str) and len(val) > 0):
                raise ConfigError(f"{field}.choice must be a non-empty list, got {val!r}")
            opts = tuple(_check_fixed(v, f"{field}.choice", fname) for v in val)
            return Dist("choice", opts)
        raise ConfigError(f"{field}: unknown distribution {kind!r}; use uniform, loguniform or choice")
    if fname == "sensor" and obj == "any":
        return Dist("any")
    return Dist("fixed", _check_fixed(obj, field, fname))


def _check_fixed(v: Any, field: str, fname: str) -> Any:
    if fname == "type":
        if v not in FAULT_CODE:
            raise ConfigError(f"{field}: unknown fault type {v!r}; choose from {', '.join(FAULT_TYPES)}")
        return v
    if fname == "sensor":
        if isinstance(v, bool) or not isinstance(v, (int, str)):
            raise ConfigError(f"{field}: a sensor is a name (e.g. 'y') or a 0-based index, got {v!r}")
        return v
    return number(v, field)


def draw(
    dist: Dist, u: np.ndarray, types: np.ndarray | None, field: str, default: float = 0.0
) -> list | np.ndarray:
    """Values of ``dist`` from uniforms ``u`` (n,); ``types`` (fault codes) resolve a by-type table, ``default``
    filling the types it does not list."""
    n = u.shape[0]
    if dist.kind == "fixed":
        return [dist.value] * n if not isinstance(dist.value, float) else np.full(n, dist.value)
    if dist.kind == "uniform":
        lo, hi = dist.value
        return lo + (hi - lo) * u
    if dist.kind == "loguniform":
        lo, hi = dist.value
        return np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * u)
    if dist.kind == "choice":
        idx = np.minimum((u * len(dist.value)).astype(int), len(dist.value) - 1)
        return [dist.value[i] for i in idx]
    if dist.kind == "by_type":
        if types is None:
            raise ConfigError(f"{field}: a by-type table needs the fault type")
        out = np.full(n, default, dtype=float)
        for name, sub in dist.value.items():
            sel = types == FAULT_CODE[name]
            vals = np.asarray(draw(sub, u, None, f"{field}.{name}"), float)
            out[sel] = vals[sel]
        return out
    raise ConfigError(f"{field}: cannot draw from {dist.kind!r}")
