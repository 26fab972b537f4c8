"""Plant-parameter uncertainty and the noise models beyond the paper's disturbance.

The design stays nominal (Table 1); each realization flies a plant whose parameters are drawn from the
scenario's ``[plant]`` table, and may carry, besides the paper's held uniform ``d`` (Eq. 33, :mod:`lpvjax.sim.rng`):

* white Gaussian sensor noise with a standard deviation per sensor, ``y_k += sigma_n * n_k``;
* a random-walk (bias-instability) sensor error ``b_{k+1} = b_k + sigma_w sqrt(dt) n'_k``, ``b_0 = 0``
  (``sigma_w`` in sensor units per sqrt(s): after ``t`` seconds ``std(b) = sigma_w sqrt(t)``);
* a wind-gust acceleration on the translational dynamics, a first-order Gauss-Markov (Ornstein-Uhlenbeck)
  process per axis, discretized exactly: ``a_{k+1} = phi a_k + sigma_g sqrt(1 - phi^2) n''_k``,
  ``phi = exp(-dt / tau)``, ``a_0 ~ N(0, sigma_g^2)`` (stationary from the start: std ``sigma_g`` m/s^2,
  autocorrelation ``exp(-|lag| / tau)``, the first-order shaping filter of a Dryden-like gust spectrum);
  it adds to ``du/dt, dv/dt, dw/dt`` of Eq. 3, held over each step like ``R d``.

The plant of a realization (:data:`PLANT_FIELDS`): mass, inertias, arm length, a thrust coefficient
``k_thrust`` (scales the total thrust and the roll/pitch torques: they are thrust differences), a yaw-torque
coefficient ``k_torque`` (scales ``u4``) and a linear translational drag ``drag`` (kg/s:
``dv/dt += -drag/m v``); nominal 1, 1, 0.  Gravity stays nominal.  Values are drawn on the host from the
realization's own stream (:data:`lpvjax.sim.rng.PLANT`), so they do not depend on chunking; the simulator
receives them as traced arrays, so a sweep over uncertainty levels never recompiles.

Value forms of a ``[plant]`` field::

    mass = 0.75                                   # fixed
    mass = { uniform = [0.63, 0.77] }             # uniform in [lo, hi]
    mass = { normal = [0.7, 0.035] }              # normal [mean, std] (mean > 6 std for positive fields)
    Ix = { lognormal = [1.241, 0.1] }             # log-normal [median, sigma of log]
    mass = { relative = 0.1 }                     # uniform in nominal * [1 - 0.1, 1 + 0.1]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.special import ndtri

from ..errors import ConfigError
from .rng import PLANT, scenario_uniforms

__all__ = [
    "PLANT_FIELDS",
    "PLANT_NOMINAL_EXTRA",
    "GUST_AXES",
    "parse_plant",
    "plant_to_obj",
    "nominal_plant",
    "draw_plant",
    "parse_levels",
    "levels_to_obj",
    "sensor_levels",
    "parse_gust",
    "gust_coefficients",
]

#: Per-realization plant parameters: the columns of :func:`draw_plant`'s table, in order (the fields of
#: :class:`lpvjax.sim.blocks.plant.PlantParams`).
PLANT_FIELDS = ("mass", "Ix", "Iy", "Iz", "arm", "k_thrust", "k_torque", "drag")
#: Nominal values of the fields Table 1 does not have.
PLANT_NOMINAL_EXTRA = {"k_thrust": 1.0, "k_torque": 1.0, "drag": 0.0}
#: Axes of the gust acceleration (inertial frame, z down).
GUST_AXES = ("x", "y", "z")
_KINDS = ("uniform", "normal", "lognormal", "relative")


def _num(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{field} must be a finite number, got {v!r}")
    return float(v)


def parse_plant(obj: Any, field: str = "scenario.plant") -> tuple[tuple[str, tuple], ...]:
    """Parse a ``[plant]`` table into ``((name, (kind, a, b)), ...)`` (kind ``fixed``: ``(value, 0)``).

    Raises
    ------
    ConfigError
        An unknown field or distribution, or one that can draw a non-positive mass, inertia, arm or
        coefficient (or a negative drag).
    """
    if not isinstance(obj, Mapping):
        raise ConfigError(f"{field} must be a table: name = value or {{uniform = [lo, hi]}}, ...")
    out = []
    for name, v in obj.items():
        f = f"{field}.{name}"
        if name not in PLANT_FIELDS:
            raise ConfigError(f"{field}: unknown parameter {name!r}; choose from {', '.join(PLANT_FIELDS)}")
        if isinstance(v, Mapping):
            if len(v) != 1 or next(iter(v)) not in _KINDS:
                raise ConfigError(
                    f"{f}: expected a number or one of {{uniform = [lo, hi]}}, {{normal = [mean, std]}}, "
                    f"{{lognormal = [median, sigma]}}, {{relative = spread}}, got {dict(v)!r}"
                )
            ((kind, val),) = v.items()
            if kind == "relative":
                a, b = _num(val, f"{f}.relative"), 0.0
                if not 0 <= a < 1:
                    raise ConfigError(f"{f}.relative must be in [0, 1), got {a}")
            else:
                if not (isinstance(val, Sequence) and not isinstance(val, str) and len(val) == 2):
                    raise ConfigError(f"{f}.{kind} must be a list of two numbers, got {val!r}")
                a, b = _num(val[0], f"{f}.{kind}[0]"), _num(val[1], f"{f}.{kind}[1]")
                if kind == "uniform" and b < a:
                    raise ConfigError(f"{f}.uniform needs lo <= hi, got [{a}, {b}]")
                if kind in ("normal", "lognormal") and b < 0:
                    raise ConfigError(f"{f}.{kind}: the spread must be >= 0, got {b}")
            spec = (kind, a, b)
        else:
            spec = ("fixed", _num(v, f), 0.0)
        _check_support(name, spec, f)
        out.append((str(name), spec))
    return tuple(out)


def _check_support(name: str, spec: tuple, field: str) -> None:
    kind, a, b = spec
    floor = 0.0
    positive = name != "drag"
    if kind == "fixed":
        lo = a
    elif kind == "uniform":
        lo = a
    elif kind == "normal":
        lo = a - 6.0 * b
        if positive and lo <= floor:
            raise ConfigError(
                f"{field}: normal [{a}, {b}] can draw values <= 0 (mean - 6 std = {lo:.3g}); "
                "use lognormal or uniform"
            )
        if not positive and lo < floor:
            raise ConfigError(
                f"{field}: normal [{a}, {b}] can draw a negative drag; use lognormal or uniform"
            )
        return
    elif kind == "lognormal":
        lo = a
        if a <= 0:
            raise ConfigError(f"{field}.lognormal: the median must be > 0, got {a}")
        return
    else:  # relative: checked against the nominal value when drawn
        return
    if (positive and lo <= floor) or (not positive and lo < floor):
        raise ConfigError(f"{field} must be {'> 0' if positive else '>= 0'}, got {lo}")


def plant_to_obj(plant: tuple) -> dict[str, Any]:
    """The TOML layout of a parsed ``[plant]`` table (round-trips through :func:`parse_plant`)."""
    out: dict[str, Any] = {}
    for name, (kind, a, b) in plant:
        out[name] = a if kind == "fixed" else ({kind: a} if kind == "relative" else {kind: [a, b]})
    return out


def nominal_plant(params) -> np.ndarray:
    """The nominal plant row (:data:`PLANT_FIELDS` order) of the design's Table 1 parameters."""
    vals = {
        "mass": params.mass,
        "Ix": params.Ix,
        "Iy": params.Iy,
        "Iz": params.Iz,
        "arm": params.arm,
        **PLANT_NOMINAL_EXTRA,
    }
    return np.array([float(vals[f]) for f in PLANT_FIELDS])


def draw_plant(plant: tuple, params, seed: int, start: int, n: int) -> np.ndarray:
    """Plant rows ``(n, 8)`` (:data:`PLANT_FIELDS` columns) of realizations ``start .. start+n-1`` (stream
    :data:`PLANT` of each).

    Fields the scenario does not list are nominal (Table 1, :data:`PLANT_NOMINAL_EXTRA`).
    """
    nom = nominal_plant(params)
    out = np.repeat(nom[None, :], n, axis=0)
    if not plant or n == 0:
        return out
    u = np.clip(scenario_uniforms(seed, start, n, len(PLANT_FIELDS), stream=PLANT), 1e-300, 1.0 - 1e-16)
    spec = dict(plant)
    for j, name in enumerate(PLANT_FIELDS):  # column j of the table and of the uniforms
        if name not in spec:
            continue
        kind, a, b = spec[name]
        uj = u[:, j]
        if kind == "fixed":
            v = np.full(n, a)
        elif kind == "uniform":
            v = a + (b - a) * uj
        elif kind == "relative":
            v = nom[j] * (1.0 + a * (2.0 * uj - 1.0))
        elif kind == "normal":
            v = a + b * ndtri(uj)
        else:  # lognormal [median, sigma of log]
            v = a * np.exp(b * ndtri(uj))
        out[:, j] = v
    return out


def parse_levels(v: Any, field: str) -> float | tuple[tuple[str, float], ...]:
    """A level per sensor: one number (every sensor) or a table ``{sensor = value}`` (the others 0)."""
    if isinstance(v, Mapping):
        out = []
        for k, x in v.items():
            val = _num(x, f"{field}.{k}")
            if val < 0:
                raise ConfigError(f"{field}.{k} must be >= 0, got {val}")
            out.append((str(k), val))
        return tuple(out)
    val = _num(v, field)
    if val < 0:
        raise ConfigError(f"{field} must be >= 0, got {val}")
    return val


def levels_to_obj(v: float | tuple) -> Any:
    return {k: x for k, x in v} if isinstance(v, tuple) else v


def sensor_levels(v: float | tuple, sensors: Sequence[str], field: str) -> np.ndarray:
    """The ``(p,)`` levels of :func:`parse_levels` for the design's sensors (names checked)."""
    if not isinstance(v, tuple):
        return np.full(len(sensors), float(v))
    out = np.zeros(len(sensors))
    for k, x in v:
        if k not in sensors:
            raise ConfigError(f"{field}.{k}: the design has no sensor {k!r} (sensors: {', '.join(sensors)})")
        out[list(sensors).index(k)] = x
    return out


def parse_gust(
    obj: Any, field: str = "scenario.disturbance.gust"
) -> tuple[tuple[float, float, float], float]:
    """``{std = sigma or [sx, sy, sz], tau = seconds}`` -> ``((sx, sy, sz), tau)``."""
    if not isinstance(obj, Mapping):
        raise ConfigError(f"{field} must be a table {{std = m/s^2 or [x, y, z], tau = s}}")
    bad = set(obj) - {"std", "tau"}
    if bad:
        raise ConfigError(f"{field}: unknown keys {sorted(bad)}; allowed std, tau")
    if "std" not in obj or "tau" not in obj:
        raise ConfigError(f"{field} needs std (m/s^2, one number or [x, y, z]) and tau (correlation time, s)")
    s = obj["std"]
    if isinstance(s, Sequence) and not isinstance(s, str):
        if len(s) != 3:
            raise ConfigError(f"{field}.std must be one number or [x, y, z], got {s!r}")
        std = tuple(_num(x, f"{field}.std[{i}]") for i, x in enumerate(s))
    else:
        std = (_num(s, f"{field}.std"),) * 3
    if any(x < 0 for x in std):
        raise ConfigError(f"{field}.std must be >= 0, got {list(std)}")
    tau = _num(obj["tau"], f"{field}.tau")
    if tau <= 0:
        raise ConfigError(f"{field}.tau must be > 0 s, got {tau}")
    return std, tau  # type: ignore[return-value]


def gust_coefficients(std: Sequence[float], tau: float, dt: float) -> tuple[float, np.ndarray, np.ndarray]:
    """``(phi, q, s0)`` of the exact discretization: ``a_{k+1} = phi a_k + q n_k``, ``a_0 = s0 n_0``."""
    phi = math.exp(-dt / tau)
    s = np.asarray(std, float)
    return phi, s * math.sqrt(1.0 - phi * phi), s
