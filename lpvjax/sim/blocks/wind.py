"""Wind: Dryden turbulence advected by the flight's mean wind (the model, its host-side scenario table and
per-flight draws, and the block of the loop).

Dryden turbulence (MIL-F-8785C low altitude): intensities, scale lengths, the exact discrete shaping filters.

Host side (NumPy): the MIL-F-8785C (and MIL-HDBK-1797) low-altitude forms, ``h`` the altitude in **feet** and
``W20`` the wind speed at 20 ft in the unit of the intensities (knots here, converted to m/s):

* scale lengths ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` (ft), valid for 10 ft <= h <= 1000 ft;
* intensities ``sigma_w = 0.1 W20``, ``sigma_u / sigma_w = sigma_v / sigma_w = 1 / (0.177 + 0.000823 h)^0.4``;
* presets (MIL-F-8785C, Fig. 11 at low altitude): light ``W20 = 15 kt``, moderate 30 kt, severe 45 kt.

Units: 1 ft = 0.3048 m, 1 kt = 1852/3600 m/s.  At h = 10 m (32.8 ft), light: ``sigma_u = sigma_v = 1.457 m/s``,
``sigma_w = 0.772 m/s``, ``L_u = L_v = 67.3 m``, ``L_w = 10 m``.

Spectra (frozen turbulence advected past the vehicle at the speed ``V``; ``Phi(omega)`` one-sided, ``omega`` in
rad/s, ``int_0^inf Phi = sigma^2``) and their shaping filters, driven by white noise of one-sided spectrum 1::

    u:    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
    v, w: H(s)   = sigma sqrt(L / (pi V)) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2

with autocorrelations ``R_u(tau) = sigma^2 exp(-V tau / L)`` and
``R_{v,w}(tau) = sigma^2 (1 - V tau / (2 L)) exp(-V tau / L)``.

Exact discretization at ``dt`` (zero approximation: the discrete output has exactly these autocorrelations at
the lags ``k dt``), in coordinates whose stationary covariance is the identity, with ``e = V dt / L``:

* u: ``x' = exp(-e) x + sqrt(1 - exp(-2 e)) n``, output ``sigma_u x``;
* v, w: the state ``[x1, x2]`` of the controllable canonical form scaled by its stationary standard deviations
  gives ``Phi = exp(-e) [[1 + e, e], [-e, 1 - e]]`` and the output ``(sigma / 2) (x1 + sqrt(3) x2)``;
  the discrete noise covariance is ``Q = I - Phi Phi^T`` (the stationary covariance is invariant:
  ``P = Phi P Phi^T + Q`` with ``P = I``; equal to Van Loan's integral, checked in the tests), computed without
  cancellation (``Q_11 = exp(-2e) (e^{2e} - 1 - 2e - 2e^2)`` is ``O(e^3)``: a series for small ``e``), and
  ``Gamma`` its lower Cholesky factor.

The five states (u; v1, v2; w1, w2) form one block-diagonal ``x_{k+1} = Phi x_k + Gamma n_k`` with
``n_k ~ N(0, I_5)`` and ``x_0 = n_0`` (stationary from the first sample), output ``C x`` in the wind axes
(along-wind, cross-wind, vertical, z down).  The wind of the world frame (``x``, ``y`` horizontal, ``z`` down)
rotates the along/cross components by the mean-wind direction ``chi`` (the heading the wind blows *toward*,
from ``+x`` toward ``+y``) and adds the mean wind: ``w = [c (U + u) - s v, s (U + u) + c v, w]``,
``c, s = cos chi, sin chi`` (MIL-F-8785C: at low altitude the turbulence axes are aligned with the mean wind).

JAX side: :func:`turbulence_start`, :func:`turbulence_output`, :func:`turbulence_step` for ONE realization, every parameter an array
(:class:`DrydenParams`), so turbulence levels, mean winds and scale lengths are traced and never recompile.

**The scenario's wind** (host side): the wind of a scenario (host side): the ``[disturbance] wind`` table, per-flight draws, traced parameters.

Layout (every key optional except one of ``preset``, ``w20``, ``sigma``)::

    [disturbance]
    wind = { preset = "light",                       # MIL-F-8785C: light / moderate / severe (W20 15 / 30 / 45 kt)
             altitude = 10.0,                        # m (10 ft .. 1000 ft), default 10
             mean_speed = { uniform = [0.0, 5.0] },  # m/s, mean wind per flight (default 0)
             direction = { uniform = [0, 360] },     # deg, heading the mean wind blows toward, +x toward +y
             min_speed = 1.0,                        # m/s, floor of the frozen-turbulence advection speed
             drag_xy = 0.15, drag_z = 0.15,          # 1/s, rotor drag per unit mass (lpvjax.sim.blocks.plant)
             drag_quad = 0.0 }                       # 1/m, bluff-body rho C_d A / (2 m)

``w20 = 20.0`` (kt) replaces the preset; ``sigma = 1.2`` or ``[su, sv, sw]`` (m/s) and ``length = 50.0`` or
``[Lu, Lv, Lw]`` (m) override the MIL-F-8785C values (:func:`low_altitude`).  Values of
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

**The block**: dryden turbulence advected by the flight's mean wind, world frame (m/s).

State: the five filter states ``x_k`` and the world wind ``w_k``; ``x_0 = n_0``, ``x_k = Phi x_{k-1} + Gamma n_k``
with the realization's traced :class:`DrydenParams` (``real.wind``, host-computed by
:func:`wind_params`) and the normals of stream :data:`lpvjax.sim.rng.TURBULENCE`.  ``w_k`` is
held over the plant's RK4 step, where it enters the rotor drag on the airspeed (:mod:`.plant`).  Without a wind
in the scenario the block carries no state and draws nothing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np

from ...errors import ConfigError
from .. import threefry
from ..prepare import StepConfig
from ..rng import TURBULENCE, WIND_DRAW, draw_noise, realization_keys, scenario_uniforms
from .base import Ctx, Signals, Stage
from .plant import DragCoefficients

__all__ = [
    "NAME",
    "FT",
    "KT",
    "PRESETS",
    "ALTITUDE_RANGE",
    "N_STATES",
    "DrydenParams",
    "low_altitude",
    "filter_matrices",
    "dryden_params",
    "autocorrelation",
    "turbulence_start",
    "turbulence_output",
    "turbulence_step",
    "turbulence_sequence",
    "reference_sequence",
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
    "State",
    "used",
    "draw",
    "init",
    "advance",
    "update",
    "STAGE",
]

#: Metres per foot and metres per second per knot.
FT = 0.3048
KT = 1852.0 / 3600.0
#: MIL-F-8785C low-altitude turbulence presets: the wind speed at 20 ft, W20 (kt).
PRESETS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Altitudes (m) of the low-altitude forms: 10 ft to 1000 ft.
ALTITUDE_RANGE = (10.0 * FT, 1000.0 * FT)
#: States of the three shaping filters (u: 1, v: 2, w: 2).
N_STATES = 5
_SQRT3 = math.sqrt(3.0)


class DrydenParams(NamedTuple):
    """One realization's turbulence (batched over realizations on the host: a leading axis on every field)."""

    Phi: Any  # (5, 5) state transition, block-diagonal u | v | w
    Gamma: Any  # (5, 5) lower Cholesky factor of the discrete noise covariance
    C: Any  # (3, 5) output in the wind axes (along, cross, vertical), m/s
    heading: Any  # (2,) cos chi, sin chi of the mean-wind direction chi
    mean: Any  # () mean wind speed U (m/s)


def low_altitude(w20_kt: float, altitude_m: float, field: str = "wind") -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude intensities ``(sigma_u, sigma_v, sigma_w)`` (m/s) and scale lengths (m).

    Parameters
    ----------
    w20_kt : float
        Wind speed at 20 ft (kt): 15 light, 30 moderate, 45 severe (:data:`PRESETS`).
    altitude_m : float
        Altitude above ground (m), within :data:`ALTITUDE_RANGE`.
    field : str
        The table the errors name.

    Raises
    ------
    ConfigError
        An altitude outside 10 ft .. 1000 ft, or a negative ``w20``.
    """
    lo, hi = ALTITUDE_RANGE
    if not lo - 1e-12 <= altitude_m <= hi + 1e-12:
        raise ConfigError(
            f"{field}.altitude must be in [{lo:.3f}, {hi:.1f}] m (MIL-F-8785C low altitude, 10 ft to "
            f"1000 ft), got {altitude_m}; give sigma and length instead outside it"
        )
    if not w20_kt >= 0:
        raise ConfigError(f"{field}.w20 must be >= 0 kt, got {w20_kt}")
    h = altitude_m / FT  # ft
    base = 0.177 + 0.000823 * h
    L_uv = h / base**1.2  # ft
    sigma_w = 0.1 * w20_kt * KT  # m/s
    sigma_uv = sigma_w / base**0.4
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([L_uv, L_uv, h]) * FT


def _r3(x: np.ndarray) -> np.ndarray:
    """``e^x - 1 - x - x^2/2`` without cancellation (series below 1: 30 terms, relative error < 1e-16)."""
    x = np.asarray(x, float)
    small = x < 1.0
    xs = np.where(small, x, 0.0)
    term = xs**3 / 6.0
    s = term.copy()
    for n in range(4, 34):
        term = term * xs / n
        s = s + term
    direct = np.expm1(x) - x - 0.5 * x * x
    return np.where(small, s, direct)


def filter_matrices(sigma: np.ndarray, length: np.ndarray, speed: np.ndarray, dt: float):
    """``(Phi, Gamma, C)`` of the exact discrete filters (module docstring) for ``n`` realizations.

    Parameters
    ----------
    sigma, length : array, shape (n, 3)
        Intensities (m/s) and scale lengths (m) of u, v, w.
    speed : array, shape (n,)
        Advection speed ``V`` (m/s, > 0: the floored mean wind, :func:`lpvjax.sim.blocks.wind.effective_speed`).
    dt : float
        Sample time (s).

    Returns
    -------
    Phi, Gamma : array, shape (n, 5, 5)
    C : array, shape (n, 3, 5)
    """
    sigma = np.atleast_2d(np.asarray(sigma, float))
    length = np.atleast_2d(np.asarray(length, float))
    speed = np.atleast_1d(np.asarray(speed, float))
    n = speed.shape[0]
    e = speed[:, None] * dt / length  # (n, 3): V dt / L per axis
    Phi = np.zeros((n, N_STATES, N_STATES))
    Gam = np.zeros((n, N_STATES, N_STATES))
    C = np.zeros((n, 3, N_STATES))
    # u, first order: phi = exp(-e), q = sqrt(1 - phi^2)
    Phi[:, 0, 0] = np.exp(-e[:, 0])
    Gam[:, 0, 0] = np.sqrt(-np.expm1(-2.0 * e[:, 0]))
    C[:, 0, 0] = sigma[:, 0]
    for axis, j in ((1, 1), (2, 3)):  # v: states 1-2, w: states 3-4
        ea = e[:, axis]
        ex = np.exp(-ea)
        Phi[:, j, j], Phi[:, j, j + 1] = ex * (1.0 + ea), ex * ea
        Phi[:, j + 1, j], Phi[:, j + 1, j + 1] = -ex * ea, ex * (1.0 - ea)
        x = 2.0 * ea
        ex2 = np.exp(-x)
        r3 = _r3(x)
        q11 = ex2 * r3  # 1 - e^{-2e} (1 + 2e + 2e^2)
        q12 = ex2 * 0.5 * x * x  # 2 e^2 e^{-2e}
        l11 = np.sqrt(q11)
        l21 = q12 / l11
        # with q22 = e^{-x} (2x + r3) = 1 - e^{-2e} (1 - 2e + 2e^2):
        # q22 - q12^2 / q11 = e^{-x} (2x + r3 - x^4 / (4 r3)): about x / 2, no cancellation
        l22 = np.sqrt(ex2 * (2.0 * x + r3 - 0.25 * x**4 / r3))
        Gam[:, j, j], Gam[:, j + 1, j], Gam[:, j + 1, j + 1] = l11, l21, l22
        C[:, axis, j], C[:, axis, j + 1] = 0.5 * sigma[:, axis], 0.5 * _SQRT3 * sigma[:, axis]
    return Phi, Gam, C


def dryden_params(sigma, length, speed, mean, direction_deg, dt: float) -> DrydenParams:
    """Batched :class:`DrydenParams` (NumPy, leading axis ``n``) of :func:`filter_matrices` and the mean wind.

    ``speed`` is the advection speed of the filters (the floored mean wind), ``mean`` the mean wind added to
    the output, ``direction_deg`` the heading the mean wind blows toward (deg, from ``+x`` toward ``+y``).
    """
    Phi, Gam, C = filter_matrices(sigma, length, speed, dt)
    chi = np.deg2rad(np.atleast_1d(np.asarray(direction_deg, float)))
    return DrydenParams(
        Phi=Phi,
        Gamma=Gam,
        C=C,
        heading=np.stack([np.cos(chi), np.sin(chi)], axis=-1),
        mean=np.atleast_1d(np.asarray(mean, float)),
    )


def autocorrelation(sigma, length, speed, tau) -> np.ndarray:
    """Dryden autocorrelations ``(..., 3)`` at lags ``tau`` (s): u ``sigma^2 e^{-a}``, v, w
    ``sigma^2 (1 - a/2) e^{-a}``, ``a = V |tau| / L``."""
    sigma, length = np.asarray(sigma, float), np.asarray(length, float)
    a = np.asarray(speed, float) * np.abs(np.asarray(tau, float))[..., None] / length
    shape = np.stack([np.ones_like(a[..., 0]), 1.0 - 0.5 * a[..., 1], 1.0 - 0.5 * a[..., 2]], axis=-1)
    return sigma**2 * shape * np.exp(-a)


# ---- JAX: one realization (params of ONE realization, no leading axis)


def turbulence_start(params: DrydenParams, n0):
    """Stationary initial state ``x_0 = n_0`` (the filters' coordinates have identity covariance): ``(5,)``."""
    return jnp.asarray(n0, jnp.asarray(params.Phi).dtype)


def turbulence_output(params: DrydenParams, x):
    """World-frame wind velocity ``(3,)`` (m/s, z down) of state ``x``: turbulence rotated by ``chi`` plus ``U``."""
    g = params.C @ x  # along, cross, vertical
    c, s = params.heading[0], params.heading[1]
    along = params.mean + g[0]
    return jnp.stack([c * along - s * g[1], s * along + c * g[1], g[2]])


def turbulence_step(params: DrydenParams, x, n_k):
    """``x_k = Phi x_{k-1} + Gamma n_k``; returns ``(x_k, wind_k)`` (world frame, m/s)."""
    dtype = jnp.asarray(params.Phi).dtype
    x_new = params.Phi @ x + params.Gamma @ jnp.asarray(n_k, dtype)
    return x_new, turbulence_output(params, x_new)


def turbulence_sequence(params: DrydenParams, normals):
    """Wind ``(K, 3)`` of one realization from its normals ``(K, 5)`` (``x_0 = n_0``), by ``lax.scan``."""
    x0 = turbulence_start(params, normals[0])

    def body(x, n):
        x, w = turbulence_step(params, x, n)
        return x, w

    _, ws = jax.lax.scan(body, x0, normals[1:])
    return jnp.concatenate([turbulence_output(params, x0)[None, :], ws])


def reference_sequence(params: DrydenParams, normals: np.ndarray) -> np.ndarray:
    """NumPy loop of :func:`sequence` for one realization (the reference of the tests)."""
    Phi, Gam, C = (np.asarray(a, float) for a in (params.Phi, params.Gamma, params.C))
    c, s = (float(v) for v in np.asarray(params.heading))
    U = float(np.asarray(params.mean))
    normals = np.asarray(normals, float)
    out = np.zeros((normals.shape[0], 3))
    x = normals[0].copy()
    for k in range(normals.shape[0]):
        if k:
            x = Phi @ x + Gam @ normals[k]
        g = C @ x
        out[k] = [c * (U + g[0]) - s * g[1], s * (U + g[0]) + c * g[1], g[2]]
    return out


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
    if "sigma" in obj:
        sigma = _triple(obj["sigma"], f"{field}.sigma", False)
    else:
        assert mil is not None  # no sigma: a w20 (else the error above), so mil was made
        sigma = tuple(mil[0])
    if "length" in obj:
        length = _triple(obj["length"], f"{field}.length", True)
    else:
        assert mil is not None  # no length: mil was made
        length = tuple(mil[1])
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
        # three each: from _triple or low_altitude
        sigma=cast("tuple[float, float, float]", tuple(float(x) for x in sigma)),
        length=cast("tuple[float, float, float]", tuple(float(x) for x in length)),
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


NAME = "wind"


class State(NamedTuple):
    x: Any  # (5,) filter states of the last sample, x_k
    w: Any  # (3,) world-frame wind velocity w_k (m/s, z down)


def draw(cfg: StepConfig, real, ks):
    """Standard normals ``n_k`` of samples ``ks`` of the batch ``real``: ``(len(ks), 5, N)`` (``None`` without
    wind)."""
    return threefry.normals(real.key_t, ks, N_STATES) if cfg.wind else None


def used(cfg: StepConfig) -> bool:
    return cfg.wind


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    dtype = sig.x.dtype
    return State(x=jnp.zeros((N_STATES,), dtype), w=jnp.zeros((3,), dtype)), sig


def advance(st: State, real, k, nt) -> State:
    """``x_k``, ``w_k`` from ``x_{k-1}`` and the sample's normals (stationary start at ``k = 0``)."""
    P = real.wind
    n = nt.astype(st.x.dtype)
    x = jnp.where(k == 0, turbulence_start(P, n), P.Phi @ st.x + P.Gamma @ n)
    return State(x=x, w=turbulence_output(P, x))


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """``w_k``, held over the plant's step (the rotor drag's airspeed)."""
    new = advance(st, ctx.real, ctx.k, ctx.draws[NAME])
    return new, sig._replace(wind=new.w)


STAGE = Stage(NAME, update)
