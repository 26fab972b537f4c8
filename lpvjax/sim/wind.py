"""The wind of a scenario (host side): the ``[disturbance] wind`` table, per-flight draws, traced parameters.

Layout (every key optional except one of ``preset``, ``w20``, ``sigma``)::

    [disturbance]
    wind = { preset = "light",                       # MIL-F-8785C: light / moderate / severe (W20 15 / 30 / 45 kt)
             altitude = 10.0,                        # m (10 ft .. 1000 ft), default 10
             mean_speed = { uniform = [0.0, 5.0] },  # m/s, mean wind per flight (default 0)
             direction = { uniform = [0, 360] },     # deg, heading the mean wind blows toward, +x toward +y
             min_speed = 1.0,                        # m/s, floor of the frozen-turbulence advection speed
             drag_xy = 0.15, drag_z = 0.15,          # 1/s, rotor drag per unit mass (lpvjax.sim.aero)
             drag_quad = 0.0 }                       # 1/m, bluff-body rho C_d A / (2 m)

``w20 = 20.0`` (kt) replaces the preset; ``sigma = 1.2`` or ``[su, sv, sw]`` (m/s) and ``length = 50.0`` or
``[Lu, Lv, Lw]`` (m) override the MIL-F-8785C values (:func:`lpvjax.sim.dryden.low_altitude`).  Values of
``mean_speed``, ``direction`` and the drag coefficients: a number or ``{uniform = [lo, hi]}``, drawn per flight
from the realization's own stream :data:`lpvjax.sim.rng.WIND_DRAW` (columns :data:`DRAW_FIELDS`, each its own:
adding a random field never moves another), so the draws do not depend on chunking.

**The mean speed floor.**  Frozen turbulence (Taylor's hypothesis) turns the spatial Dryden spectra into time
spectra at the advection speed ``V``: time scales ``L/V``.  A hovering vehicle's ``V`` is the mean wind ``U``; as
``U -> 0`` the time scale diverges (a frozen, constant wind per flight) although real turbulence then still
decorrelates, by its own eddy turnover in a time of the order ``L / sigma_u`` (46 s for light turbulence at
10 m: the speed ``sigma_u`` = 1.5 m/s), and a vehicle that tracks set points moves through the air at about
1 m/s.  The filters therefore advect at ``V = max(U, min_speed)``, default 1 m/s (``L_u / V`` = 67 s at 10 m, the
length of a flight); the mean wind added to the output stays ``U``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np

from ..errors import ConfigError
from .aero import DragCoefficients
from .dryden import N_STATES, PRESETS, DrydenParams, dryden_params, low_altitude
from .rng import TURBULENCE, WIND_DRAW, draw_noise, realization_keys, scenario_uniforms

__all__ = [
    "WIND_KEYS",
    "DRAW_FIELDS",
    "DEFAULT_MIN_SPEED",
    "WindSpec",
    "parse_value",
    "draw_value",
    "parse_wind",
    "effective_speed",
    "draw_wind",
    "wind_params",
    "turbulence_normals",
]

WIND_KEYS = (
    "preset",
    "w20",
    "altitude",
    "sigma",
    "length",
    "mean_speed",
    "direction",
    "min_speed",
    "drag_xy",
    "drag_z",
    "drag_quad",
)
#: Columns of the per-flight uniforms of stream WIND_DRAW.
DRAW_FIELDS = ("mean_speed", "direction", "drag_xy", "drag_z", "drag_quad")
#: Floor of the advection speed (m/s; module docstring).
DEFAULT_MIN_SPEED = 1.0
#: PX4 EKF2's rotor-drag default EKF2_MCOEF (1/s), the default of drag_xy and drag_z.
DEFAULT_DRAG = 0.15
_DEFAULT_ALTITUDE = 10.0


@dataclasses.dataclass(frozen=True)
class WindSpec:
    """A parsed ``wind`` table: resolved intensities and lengths, per-flight value specs ``(kind, lo, hi)``."""

    sigma: tuple[float, float, float]
    length: tuple[float, float, float]
    level: tuple[str, Any] = (
        "sigma",
        None,
    )  # origin of sigma: ("preset", name), ("w20", kt), ("sigma", None)
    altitude: float | None = None  # m, when the standard's formulas were used
    length_given: bool = False  # length overridden (else from the altitude)
    mean_speed: tuple[str, float, float] = ("fixed", 0.0, 0.0)
    direction: tuple[str, float, float] = ("fixed", 0.0, 0.0)
    min_speed: float = DEFAULT_MIN_SPEED
    drag_xy: tuple[str, float, float] = ("fixed", DEFAULT_DRAG, DEFAULT_DRAG)
    drag_z: tuple[str, float, float] = ("fixed", DEFAULT_DRAG, DEFAULT_DRAG)
    drag_quad: tuple[str, float, float] = ("fixed", 0.0, 0.0)

    def to_obj(self) -> dict[str, Any]:
        """The TOML layout (round-trips through :func:`parse_wind`)."""
        kind, val = self.level
        out: dict[str, Any] = {kind: val} if kind != "sigma" else {"sigma": list(self.sigma)}
        if self.altitude is not None:
            out["altitude"] = self.altitude
        if self.length_given:
            out["length"] = list(self.length)
        for key in DRAW_FIELDS:
            kind_, lo, hi = getattr(self, key)
            out[key] = lo if kind_ == "fixed" else {"uniform": [lo, hi]}
        out["min_speed"] = self.min_speed
        return out


def _num(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{field} must be a finite number, got {v!r}")
    return float(v)


def parse_value(v: Any, field: str, lower: float | None = None) -> tuple[str, float, float]:
    """A number or ``{uniform = [lo, hi]}`` -> ``(kind, lo, hi)``; ``lower``: the smallest allowed value."""
    if isinstance(v, Mapping):
        if set(v) != {"uniform"}:
            raise ConfigError(f"{field}: expected a number or {{uniform = [lo, hi]}}, got {dict(v)!r}")
        val = v["uniform"]
        if not (isinstance(val, Sequence) and not isinstance(val, str) and len(val) == 2):
            raise ConfigError(f"{field}.uniform must be a list of two numbers [lo, hi], got {val!r}")
        lo, hi = _num(val[0], f"{field}.uniform[0]"), _num(val[1], f"{field}.uniform[1]")
        if hi < lo:
            raise ConfigError(f"{field}.uniform needs lo <= hi, got [{lo}, {hi}]")
        spec = ("uniform", lo, hi)
    else:
        x = _num(v, field)
        spec = ("fixed", x, x)
    if lower is not None and spec[1] < lower:
        raise ConfigError(f"{field} must be >= {lower}, got {spec[1]}")
    return spec


def draw_value(spec: tuple[str, float, float], u: np.ndarray) -> np.ndarray:
    """Values of a :func:`parse_value` spec from the uniforms ``u`` ``(n,)``."""
    kind, lo, hi = spec
    return np.full(u.shape, lo) if kind == "fixed" else lo + (hi - lo) * u


def _triple(v: Any, field: str, strict: bool) -> tuple[float, float, float]:
    """One number (every axis) or ``[u, v, w]``, each ``>= 0`` (``> 0`` when ``strict``)."""
    if isinstance(v, Sequence) and not isinstance(v, str):
        if len(v) != 3:
            raise ConfigError(f"{field} must be one number or [u, v, w], got {v!r}")
        out = tuple(_num(x, f"{field}[{i}]") for i, x in enumerate(v))
    else:
        out = (_num(v, field),) * 3
    if any(x < 0 or (strict and x == 0) for x in out):
        raise ConfigError(f"{field} must be {'> 0' if strict else '>= 0'} on every axis, got {list(out)}")
    return out  # type: ignore[return-value]


def parse_wind(obj: Any, field: str = "scenario.disturbance.wind") -> WindSpec:
    """Parse a ``wind`` table (module docstring) into a :class:`WindSpec`.

    Raises
    ------
    ConfigError
        One line naming the field: an unknown key or preset, a preset together with ``w20``, no intensity, an
        altitude outside the low-altitude forms, a negative speed, level or coefficient.
    """
    if not isinstance(obj, Mapping):
        raise ConfigError(
            f'{field} must be a table {{preset = "light", altitude = m, mean_speed = m/s, ...}}'
        )
    bad = sorted(set(obj) - set(WIND_KEYS))
    if bad:
        raise ConfigError(f"{field}: unknown keys {bad}; allowed {', '.join(WIND_KEYS)}")
    if "preset" in obj and "w20" in obj:
        raise ConfigError(f"{field}: give preset or w20 (kt), not both")
    if "preset" in obj and obj["preset"] not in PRESETS:
        raise ConfigError(
            f"{field}.preset: unknown preset {obj['preset']!r}; choose from {', '.join(PRESETS)}"
        )
    w20 = (
        PRESETS[obj["preset"]]
        if "preset" in obj
        else (_num(obj["w20"], f"{field}.w20") if "w20" in obj else None)
    )
    if w20 is not None and w20 < 0:
        raise ConfigError(f"{field}.w20 must be >= 0 kt, got {w20}")
    if w20 is None and "sigma" not in obj:
        raise ConfigError(
            f"{field} needs an intensity: preset (light, moderate, severe), w20 (kt) or sigma (m/s)"
        )
    alt = _num(obj.get("altitude", _DEFAULT_ALTITUDE), f"{field}.altitude")
    if alt <= 0:
        raise ConfigError(f"{field}.altitude must be > 0 m, got {alt}")
    mil = None
    if w20 is not None or "length" not in obj:
        mil = low_altitude(0.0 if w20 is None else w20, alt, field)
    sigma = _triple(obj["sigma"], f"{field}.sigma", False) if "sigma" in obj else tuple(mil[0])
    length = _triple(obj["length"], f"{field}.length", True) if "length" in obj else tuple(mil[1])
    kw: dict[str, Any] = {}
    if "mean_speed" in obj:
        kw["mean_speed"] = parse_value(obj["mean_speed"], f"{field}.mean_speed", lower=0.0)
    if "direction" in obj:
        kw["direction"] = parse_value(obj["direction"], f"{field}.direction")
    if "min_speed" in obj:
        kw["min_speed"] = _num(obj["min_speed"], f"{field}.min_speed")
        if kw["min_speed"] <= 0:
            raise ConfigError(
                f"{field}.min_speed must be > 0 m/s (the advection-speed floor), got {kw['min_speed']}"
            )
    for key in ("drag_xy", "drag_z", "drag_quad"):
        if key in obj:
            kw[key] = parse_value(obj[key], f"{field}.{key}", lower=0.0)
    # sigma overrides the standard's intensities; the altitude stays when the lengths come from it
    level = (
        ("sigma", None) if "sigma" in obj else ("preset", obj["preset"]) if "preset" in obj else ("w20", w20)
    )
    return WindSpec(
        sigma=tuple(float(x) for x in sigma),
        length=tuple(float(x) for x in length),  # type: ignore
        level=level,
        altitude=alt if mil is not None else None,
        length_given="length" in obj,
        **kw,
    )


def effective_speed(mean_speed, min_speed: float):
    """The advection speed of the filters ``V = max(U, min_speed)`` (module docstring)."""
    return np.maximum(np.asarray(mean_speed, float), float(min_speed))


def draw_wind(spec: WindSpec, seed: int, start: int, n: int) -> dict[str, np.ndarray]:
    """Per-flight values ``{field: (n,)}`` (:data:`DRAW_FIELDS`) of realizations ``start .. start+n-1``."""
    specs = [getattr(spec, f) for f in DRAW_FIELDS]
    if any(s[0] == "uniform" for s in specs):
        u = scenario_uniforms(seed, start, n, len(DRAW_FIELDS), stream=WIND_DRAW)
    else:
        u = np.zeros((n, len(DRAW_FIELDS)))
    return {f: draw_value(s, u[:, j]) for j, (f, s) in enumerate(zip(DRAW_FIELDS, specs))}


def wind_params(
    spec: WindSpec, seed: int, start: int, n: int, dt: float
) -> tuple[DrydenParams, DragCoefficients]:
    """Batched (leading axis ``n``) turbulence parameters and drag coefficients of realizations ``start ..``."""
    d = draw_wind(spec, seed, start, n)
    sigma = np.broadcast_to(np.asarray(spec.sigma, float), (n, 3))
    length = np.broadcast_to(np.asarray(spec.length, float), (n, 3))
    prm = dryden_params(
        sigma, length, effective_speed(d["mean_speed"], spec.min_speed), d["mean_speed"], d["direction"], dt
    )
    return prm, DragCoefficients(xy=d["drag_xy"], z=d["drag_z"], quad=d["drag_quad"])


def turbulence_normals(seed: int, index: int, n_steps: int) -> np.ndarray:
    """The standard normals ``(n_steps, 5)`` of realization ``index``'s turbulence (stream :data:`TURBULENCE`,
    ``fold_in(key, k)`` per sample, float32 draws as every in-step stream), as float64."""
    key = realization_keys(seed, np.array([index]), TURBULENCE)[0]
    return np.asarray(_draw_normals(key, np.arange(n_steps)), dtype=np.float64)


#: The per-sample normals of one key (jitted once per length: eager vmapped threefry costs seconds).
_draw_normals = jax.jit(lambda key, ks: jax.vmap(lambda k: draw_noise(key, k, N_STATES))(ks))
