"""IMU measurement model: accelerometer specific force and gyro rates with white noise and random-walk bias.

Truth, in the conventions of :mod:`lpvjax.design.model` (world frame ``z`` down, gravity ``+g e3``; ``R`` the
body-to-world rotation of :func:`lpvjax.sim.aero.rotation`; the state's ``[u0, v0, w0]`` the world velocity,
``[p, q, r]`` the body rates)::

    specific force   f_b = R^T (a - g e3),   a = d/dt [u0, v0, w0]   (world acceleration, m/s^2)
    angular rate     omega_b = [p, q, r]                             (rad/s)

For Eq. 3, ``a = -R e3 u1 / m + g e3`` so ``f_b = [0, 0, -u1 / m]``: at hover the accelerometer reads
``[0, 0, -g]`` in body axes (the thrust, upward, is ``-z_b``; PX4 and ArduPilot's FRD accelerometers read the
same ``-g`` on ``z`` at rest).

Errors, per axis (the IMU noise model of Kalibr, ethz-asl "IMU Noise Model", used by the RotorS / PX4 SITL
Gazebo IMU plugin), sample ``k`` at ``dt``::

    y_k = truth_k + b_k + (N / sqrt(dt)) n_k          N: white-noise density (units / sqrt(Hz))
    b_{k+1} = b_k + B sqrt(dt) n'_k,  b_0 = s0 n''    B: bias random-walk density (units / s / sqrt(Hz))

so ``std(b_k - b_0) = B sqrt(k dt)``; ``s0`` is the turn-on bias (a constant per flight).  ``n_k, n'_k`` are the
12 standard normals of sample ``k`` of the stream :data:`lpvjax.sim.rng.IMU` (``fold_in(key, k)``), ``n''`` six
normals drawn from that stream's key itself.

Default figures (preset ``px4_sitl``): the RotorS / PX4 SITL Gazebo IMU plugin's defaults for an ADIS16448 (its
datasheet values, doubled): gyro ``N = 2 * 35 / 3600 / 180 pi`` = 3.39e-4 rad/s/sqrt(Hz),
``B = 2 * 4 / 3600 / 180 pi`` = 3.88e-5 rad/s^2/sqrt(Hz), turn-on 0.5 deg/s = 8.73e-3 rad/s; accelerometer
``N = 2 * 2e-3`` = 4e-3 m/s^2/sqrt(Hz), ``B = 2 * 3e-3`` = 6e-3 m/s^3/sqrt(Hz), turn-on 20 mg = 0.196 m/s^2.
(The plugin's biases are Gauss-Markov with correlation times 1000 s and 300 s; over a flight of a minute a
random walk is the same to within a few per cent.)

Scenario layout (each figure one number or ``[x, y, z]``; ``preset`` supplies the ones not given)::

    [sensors]
    imu = { preset = "px4_sitl", accel_noise = 4e-3, gyro_bias_walk = [4e-5, 4e-5, 2e-5] }
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConfigError
from .aero import rotation, rotation_np
from .rng import IMU, TILT, draw_noise, realization_keys

__all__ = [
    "IMU_FIELDS",
    "IMU_PRESETS",
    "N_CHANNELS",
    "ImuParams",
    "parse_imu",
    "imu_params",
    "specific_force",
    "init",
    "update",
    "measure",
    "imu_normals",
    "tilt_normals",
    "specific_force_np",
    "reference_sequence",
]

#: Figures of an ``imu`` table: accelerometer (m/s^2 based) then gyro (rad/s based).
IMU_FIELDS = ("accel_noise", "accel_bias_walk", "accel_bias0", "gyro_noise", "gyro_bias_walk", "gyro_bias0")
_DEG = math.pi / 180.0
#: Presets (module docstring for the sources).
IMU_PRESETS = {
    "px4_sitl": {
        "accel_noise": 2.0 * 2.0e-3,
        "accel_bias_walk": 2.0 * 3.0e-3,
        "accel_bias0": 20.0e-3 * 9.8,
        "gyro_noise": 2.0 * 35.0 / 3600.0 * _DEG,
        "gyro_bias_walk": 2.0 * 4.0 / 3600.0 * _DEG,
        "gyro_bias0": 0.5 * _DEG,
    },
    "ideal": {f: 0.0 for f in IMU_FIELDS},
}
#: Channels: specific force x, y, z (m/s^2), then rates p, q, r (rad/s).
N_CHANNELS = 6


class ImuParams(NamedTuple):
    """Discrete IMU error levels per channel (traced; accelerometer x, y, z then gyro x, y, z)."""

    white: Any  # (6,) N / sqrt(dt): per-sample white-noise std
    walk: Any  # (6,) B sqrt(dt): per-sample bias increment std
    bias0: Any  # (6,) turn-on bias std s0


def _axes(v: Any, field: str) -> tuple[float, float, float]:
    """One number (every axis) or ``[x, y, z]``, each finite and ``>= 0``."""
    seq = isinstance(v, Sequence) and not isinstance(v, str)
    if seq and len(v) != 3:
        raise ConfigError(f"{field} must be one number or [x, y, z], got {v!r}")
    out = []
    for i, x in enumerate(v if seq else [v]):
        name = f"{field}[{i}]" if seq else field
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0:
            raise ConfigError(f"{name} must be a finite number >= 0, got {x!r}")
        out.append(float(x))
    return tuple(out) if seq else (out[0],) * 3  # type: ignore[return-value]


def parse_imu(obj: Any, field: str = "scenario.sensors.imu") -> dict[str, tuple[float, float, float]]:
    """Parse an ``imu`` table into ``{figure: (x, y, z)}`` for every :data:`IMU_FIELDS` figure.

    Raises
    ------
    ConfigError
        An unknown key or preset, or a negative or non-numeric figure (the message names it).
    """
    if not isinstance(obj, Mapping):
        raise ConfigError(f'{field} must be a table {{preset = "px4_sitl", accel_noise = ..., ...}}')
    bad = sorted(set(obj) - set(IMU_FIELDS) - {"preset"})
    if bad:
        raise ConfigError(f"{field}: unknown keys {bad}; allowed preset, {', '.join(IMU_FIELDS)}")
    preset = obj.get("preset", "px4_sitl")
    if preset not in IMU_PRESETS:
        raise ConfigError(f"{field}.preset: unknown preset {preset!r}; choose from {', '.join(IMU_PRESETS)}")
    base = IMU_PRESETS[preset]
    return {f: _axes(obj[f], f"{field}.{f}") if f in obj else (base[f],) * 3 for f in IMU_FIELDS}


def imu_params(spec: Mapping[str, Sequence[float]], dt: float, dtype=np.float64) -> ImuParams:
    """The discrete :class:`ImuParams` at ``dt`` of a :func:`parse_imu` result."""
    a = lambda f: np.asarray(spec[f], float)  # noqa: E731
    white = np.concatenate([a("accel_noise"), a("gyro_noise")]) / math.sqrt(dt)
    walk = np.concatenate([a("accel_bias_walk"), a("gyro_bias_walk")]) * math.sqrt(dt)
    bias0 = np.concatenate([a("accel_bias0"), a("gyro_bias0")])
    return ImuParams(white=white.astype(dtype), walk=walk.astype(dtype), bias0=bias0.astype(dtype))


def specific_force(accel_world, attitude, g):
    """``f_b = R^T (a - g e3)`` (m/s^2, body axes) of the world acceleration ``a`` (z down)."""
    R = rotation(attitude)
    return R.T @ (accel_world - jnp.stack([0.0, 0.0, g]).astype(accel_world.dtype))


def init(params: ImuParams, n0):
    """The turn-on bias ``b_0 = s0 n''`` ``(6,)``."""
    return params.bias0 * jnp.asarray(n0, jnp.asarray(params.bias0).dtype)


def update(params: ImuParams, bias, f_b, omega, n_k):
    """Measurement of sample ``k`` and the next bias: ``(b_{k+1}, y_k (6,))`` (``n_k``: 12 normals)."""
    n_k = jnp.asarray(n_k, bias.dtype)
    y = jnp.concatenate([f_b, omega]) + bias + params.white * n_k[:N_CHANNELS]
    return bias + params.walk * n_k[N_CHANNELS:], y


def measure(params: ImuParams, bias, x, xdot, g, n_k):
    """:func:`update` from the plant state ``x`` (12,) and its derivative ``xdot`` at ``t_k`` (Eq. 1 order)."""
    return update(params, bias, specific_force(xdot[6:9], x[3:6], g), x[9:12], n_k)


def imu_normals(seed: int, index: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Realization ``index``'s turn-on normals ``(6,)`` and per-sample normals ``(n_steps, 12)`` (stream
    :data:`IMU`; float32 draws as every in-step stream), as float64."""
    key = realization_keys(seed, np.array([index]), IMU)[0]
    n0, nk = _draw_normals(key, np.arange(n_steps))
    return np.asarray(n0, np.float64), np.asarray(nk, np.float64)


def tilt_normals(seed: int, index: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Realization ``index``'s attitude-error normals (stream :data:`~lpvjax.sim.rng.TILT`): ``(3,)`` from the key
    itself and ``(n_steps, 3)`` per sample, as float64 (:mod:`lpvjax.sim.blocks.imu`)."""
    key = realization_keys(seed, np.array([index]), TILT)[0]
    e0, ek = _draw_tilt(key, np.arange(n_steps))
    return np.asarray(e0, np.float64), np.asarray(ek, np.float64)


@jax.jit
def _draw_tilt(key, ks):
    return jax.random.normal(key, (3,), dtype=jnp.float32), jax.vmap(lambda k: draw_noise(key, k, 3))(ks)


@jax.jit
def _draw_normals(key, ks):
    """Turn-on normals from the stream key itself, per-sample normals from ``fold_in(key, k)`` (jitted once per
    length: eager vmapped threefry costs seconds)."""
    n0 = jax.random.normal(key, (N_CHANNELS,), dtype=jnp.float32)
    return n0, jax.vmap(lambda k: draw_noise(key, k, 2 * N_CHANNELS))(ks)


def specific_force_np(accel_world, attitude, g: float) -> np.ndarray:
    """NumPy reference of :func:`specific_force`."""
    return rotation_np(attitude).T @ (np.asarray(accel_world, float) - np.array([0.0, 0.0, g]))


def reference_sequence(
    params: ImuParams, f_b: np.ndarray, omega: np.ndarray, n0: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    """NumPy loop: the measurements ``(K, 6)`` of the truths ``f_b, omega`` ``(K, 3)``."""
    white, walk, s0 = (np.asarray(a, float) for a in params)
    b = s0 * np.asarray(n0, float)
    out = np.zeros((f_b.shape[0], N_CHANNELS))
    for k in range(f_b.shape[0]):
        out[k] = np.concatenate([f_b[k], omega[k]]) + b + white * normals[k, :N_CHANNELS]
        b = b + walk * normals[k, N_CHANNELS:]
    return out
