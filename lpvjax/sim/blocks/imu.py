"""IMU measurement model: accelerometer specific force and gyro rates with white noise and random-walk bias.

Truth, in the conventions of :mod:`lpvjax.design.model` (world frame ``z`` down, gravity ``+g e3``; ``R`` the
body-to-world rotation of :func:`lpvjax.sim.blocks.plant.rotation`; the state's ``[u0, v0, w0]`` the world velocity,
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

Preset ``ekf2_default``: the noise PX4's EKF2 assumes by default (PX4-Autopilot ``src/modules/ekf2/module.yaml``,
``params_accel_bias.yaml``, ``params_gyro_bias.yaml``; how they enter: ``EKF/covariance.cpp``).  ``EKF2_ACC_NOISE``
= 0.35 m/s^2 and ``EKF2_GYR_NOISE`` = 0.015 rad/s are per-sample stds at the prediction step ``EKF2_PREDICT_US``
= 10000 us (the delta velocity's variance is ``(dt sigma)^2``), i.e. densities ``sigma sqrt(dt)`` = 0.035
m/s^2/sqrt(Hz) and 1.5e-3 rad/s/sqrt(Hz).  ``EKF2_ACC_B_NOISE`` = 3e-3 m/s^3 and ``EKF2_GYR_B_NOISE`` = 1e-3
rad/s^2 are not densities: covariance.cpp adds ``(dt B)^2`` to the bias variance each 10 ms step, a random walk
of density ``B sqrt(dt)`` = 3e-4 m/s^3/sqrt(Hz) and 1e-4 rad/s^2/sqrt(Hz).  The turn-on biases are the 1-sigma
switch-on biases EKF2 starts its bias states with, ``EKF2_ABIAS_INIT`` = 0.2 m/s^2 and ``EKF2_GBIAS_INIT`` = 0.1
rad/s.  (EKF2 stops adding bias noise once a bias variance exceeds the white noise's; a random walk here does not.)

Preset ``flight_vibration``: the accelerometer white noise measured in flight, 0.06 m/s^2/sqrt(Hz) (the median of
0.03-0.12 m/s^2/sqrt(Hz) on 30 ArduCopter quads with vibration levels of 2-11 m/s^2: the project's figure, its
logs not checked here).  The gyro white noise is
project choice, not measured: ``px4_sitl``'s scaled by the same ratio as the accelerometer's (0.06 / 4e-3 = 15),
5.09e-3 rad/s/sqrt(Hz), since vibration raises both.  The biases (walks and turn-on) are ``px4_sitl``'s, also
project choice: vibration is broadband noise, not a bias source in this model.

Scenario layout (each figure one number or ``[x, y, z]``; ``preset`` supplies the ones not given)::

    [imu]
    preset = "px4_sitl"
    accel_noise = 4e-3
    gyro_bias_walk = [4e-5, 4e-5, 2e-5]

The block: the IMU the kinematic residual generator reads : accelerometer and gyro with white noise
and random-walk bias, rotated to the world frame by an *estimated* attitude.

Truth over the sample ``k`` (the plant's RK4 step from ``x_k`` to ``x_{k+1}``)::

    a_k = (v_{k+1} - v_k) / dt            world acceleration (the IMU's delta velocity), v = [u0, v0, w0]
    f_k = R(att_k)^T (a_k - g e3)         specific force, body axes (specific_force)

Measured (:func:`measurement`: ``f_m = f_k + b_a + N_a / sqrt(dt) n``), then rotated by the estimated
attitude ``att_hat = att_k + e_k``, ``e_k`` a first-order Gauss-Markov attitude error per angle (std ``sigma``,
correlation time ``tau``: what the vehicle's attitude estimator leaves; stationary from the start)::

    a_m = R(att_hat) f_m + g e3,   omega_m = (psi_{k+1} - psi_k) / dt + (gyro z error)

(the gyro's yaw rate with the small-angle map of the z gyro's error).  With ``[imu] attitude = "mahony"`` the
attitude estimate is instead the output of an attitude estimator driven by the IMU's own gyro and accelerometer
measurement and the loop's yaw sensor (:mod:`.attitude`, Mahony's filter as PX4's attitude_estimator_q): ``R_hat``
is its rotation at sample ``k``, ``R(att_hat_{k+1})`` the one after its update with sample ``k``'s measurement,
and its error ``wrap(att_hat_k - att_k)`` is the traced signal ``att_err`` (rad, ``x[3:6]`` order).  ``a_m - a_k`` is then the rotated
accelerometer error plus ``(R(att_hat) R(att)^T - I)(a_k - g e3)``, about ``g e`` horizontally at hover.  Streams
:data:`lpvjax.sim.rng.IMU` (12 normals per sample, the six turn-on normals from the key itself, as
:func:`imu_normals`) and :data:`lpvjax.sim.rng.TILT` (3 per sample, 3 from the key).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import DTypeLike

from ...choices import AttitudeModel, Residuals, parse
from ...errors import ConfigError
from .. import threefry
from ..faults import fault_values, target_onehot
from ..prepare import StepConfig
from ..rng import IMU, TILT, draw_noise, realization_keys
from ..uncertainty import gust_coefficients
from . import attitude
from .base import Ctx, Signals, Stage
from .plant import rotation, rotation_np

__all__ = [
    "NAME",
    "IMU_FIELDS",
    "IMU_PRESETS",
    "N_CHANNELS",
    "TILT_DEFAULT",
    "SIGNALS",
    "TRACES",
    "estimator",
    "attitude_params",
    "ImuParams",
    "parse_imu",
    "parse_imu_table",
    "imu_table_to_obj",
    "imu_params",
    "specific_force",
    "turn_on",
    "measurement",
    "measure_state",
    "imu_normals",
    "tilt_normals",
    "specific_force_np",
    "reference_sequence",
    "State",
    "Params",
    "used",
    "params",
    "draw",
    "init",
    "measure",
    "update",
    "STAGE",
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
    "ekf2_default": {
        "accel_noise": 0.35 * math.sqrt(0.01),
        "accel_bias_walk": 3.0e-3 * math.sqrt(0.01),
        "accel_bias0": 0.2,
        "gyro_noise": 0.015 * math.sqrt(0.01),
        "gyro_bias_walk": 1.0e-3 * math.sqrt(0.01),
        "gyro_bias0": 0.1,
    },
    "flight_vibration": {
        "accel_noise": 0.06,
        "accel_bias_walk": 2.0 * 3.0e-3,
        "accel_bias0": 20.0e-3 * 9.8,
        "gyro_noise": 0.06 / (2.0 * 2.0e-3) * 2.0 * 35.0 / 3600.0 * _DEG,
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
    return {f: _axes(obj[f], f"{field}.{f}") if f in obj else (base[f], base[f], base[f]) for f in IMU_FIELDS}


def imu_params(spec: Mapping[str, Sequence[float]], dt: float, dtype: DTypeLike = np.float64) -> ImuParams:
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


def turn_on(params: ImuParams, n0):
    """The turn-on bias ``b_0 = s0 n''`` ``(6,)``."""
    return params.bias0 * jnp.asarray(n0, jnp.asarray(params.bias0).dtype)


def measurement(params: ImuParams, bias, f_b, omega, n_k):
    """Measurement of sample ``k`` and the next bias: ``(b_{k+1}, y_k (6,))`` (``n_k``: 12 normals)."""
    n_k = jnp.asarray(n_k, bias.dtype)
    y = jnp.concatenate([f_b, omega]) + bias + params.white * n_k[:N_CHANNELS]
    return bias + params.walk * n_k[N_CHANNELS:], y


def measure_state(params: ImuParams, bias, x, xdot, g, n_k):
    """:func:`measurement` from the plant state ``x`` (12,) and its derivative ``xdot`` at ``t_k`` (Eq. 1 order)."""
    return measurement(params, bias, specific_force(xdot[6:9], x[3:6], g), x[9:12], n_k)


def imu_normals(seed: int, index: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Realization ``index``'s turn-on normals ``(6,)`` and per-sample normals ``(n_steps, 12)`` (stream
    :data:`IMU`; float32 draws as every in-step stream), as float64."""
    key = realization_keys(seed, np.array([index]), IMU)[0]
    n0, nk = _draw_normals(key, np.arange(n_steps))
    return np.asarray(n0, np.float64), np.asarray(nk, np.float64)


def tilt_normals(seed: int, index: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Realization ``index``'s attitude-error normals (stream :data:`~lpvjax.sim.rng.TILT`): ``(3,)`` from the key
    itself and ``(n_steps, 3)`` per sample, as float64 ."""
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


#: Attitude-estimate error of the default IMU table (project choice, docs/robust.md): 0.3 deg, 30 s.
TILT_DEFAULT = {"tilt_std": 0.3 * math.pi / 180.0, "tilt_tau": 30.0}


def parse_imu_table(obj: Any, field: str = "scenario.imu") -> tuple[tuple[str, Any], ...]:
    """An ``[imu]`` table as a hashable tuple of ``(figure, value)``: every IMU figure per axis, then the tilt
    error (``attitude = "gauss_markov"``, the default, not recorded) or ``attitude = "mahony"`` and the
    estimator's gains (:data:`lpvjax.sim.blocks.attitude.DEFAULTS`)."""
    if not isinstance(obj, Mapping):
        raise ConfigError(
            f'{field} must be a table {{preset = "px4_sitl", accel_noise = ..., tilt_std = ...}}'
        )
    model = parse(AttitudeModel, obj.get("attitude", AttitudeModel.GAUSS_MARKOV), f"{field}.attitude")
    mahony = model == AttitudeModel.MAHONY
    for k in TILT_DEFAULT if mahony else attitude.DEFAULTS:
        if k in obj:
            fix = (
                "the estimator makes the attitude error: remove it"
                if mahony
                else 'set attitude = "mahony" or remove it'
            )
            raise ConfigError(
                f"{field}.{k} is a key of attitude = {'gauss_markov' if mahony else 'mahony'}; {fix}"
            )
    rest = {k: v for k, v in obj.items() if k not in TILT_DEFAULT and k not in attitude.DEFAULTS}
    rest.pop("attitude", None)
    figs = parse_imu(rest, field)
    out: list[tuple[str, Any]] = [(k, tuple(v)) for k, v in figs.items()]
    if mahony:
        return tuple(out) + _parse_estimator(obj, field)
    for k, default in TILT_DEFAULT.items():
        v = obj.get(k, default)
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or v < 0
            or (k == "tilt_tau" and v <= 0)
        ):
            raise ConfigError(
                f"{field}.{k} must be a finite number {'> 0' if k == 'tilt_tau' else '>= 0'}, got {v!r}"
            )
        out.append((k, float(v)))
    return tuple(out)


def _parse_estimator(obj: Mapping, field: str) -> tuple[tuple[str, Any], ...]:
    """``("attitude", "mahony")`` and the estimator's gains, completed with their defaults."""
    out: list[tuple[str, Any]] = [("attitude", str(AttitudeModel.MAHONY))]
    for k, default in attitude.DEFAULTS.items():
        v = obj.get(k, default)
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise ConfigError(f"{field}.{k} must be true or false, got {v!r}")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{field}.{k} must be a finite number >= 0, got {v!r}")
        out.append((k, v if isinstance(default, bool) else float(v)))
    return tuple(out)


def estimator(table: Mapping[str, Any] | None) -> AttitudeModel:
    """The attitude model of a parsed ``[imu]`` table (``None``: no table, the default)."""
    return AttitudeModel((table or {}).get("attitude", AttitudeModel.GAUSS_MARKOV))


def attitude_params(table: Mapping[str, Any], dtype: DTypeLike = np.float64) -> attitude.AttParams:
    """The estimator's traced gains of a parsed ``[imu]`` table with ``attitude = "mahony"``."""
    f = lambda v: np.asarray(v, dtype)  # noqa: E731
    return attitude.AttParams(
        w_acc=f(table["w_acc"]),
        w_mag=f(table["w_mag"]),
        w_bias=f(table["w_bias"]),
        bias_max=f(table["bias_max"]),
        acc_comp=f(1.0 if table["acc_comp"] else 0.0),
        aligned=f(1.0 if table.get("aligned", False) else 0.0),
    )


def imu_table_to_obj(table: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    """The TOML layout of :func:`parse_imu_table`'s result (round-trips)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in table}


NAME = "imu"
SIGNALS = {"att_err": None}  # (3,) the attitude estimator's error at sample k (rad; attitude = "mahony")
TRACES = ("att_err",)


class State(NamedTuple):
    bias: Any  # (6,) accelerometer then gyro bias b_k
    tilt: Any  # (3,) attitude-estimate error e_k (psi, theta, phi order of x[3:6]); None with the estimator
    R_hat: Any  # (3, 3) R(att_k + e_k): made at the previous sample for dR, carried (6 trig. fewer); None likewise
    att: Any = None  # attitude.AttState of the estimator (attitude = "mahony"), else None
    stuck: Any = None  # (F,) the value each stuck-at fault slot holds (the IMU's faults); None without faults


class Params(NamedTuple):
    imu: Any  # ImuParams (traced levels)
    phi: Any  # () exp(-dt / tau) of the attitude error (None with the estimator)
    q: Any  # (3,) its innovation std sigma sqrt(1 - phi^2)
    s0: Any  # (3,) its stationary std
    att: Any = None  # attitude.AttParams (attitude = "mahony"), else None


def used(cfg: StepConfig) -> bool:
    return cfg.residuals == Residuals.IMU


def params(plan) -> Params:
    """The IMU's traced levels: the scenario's ``[imu]`` table, or the ``px4_sitl`` preset."""
    cfg, sc = plan.cfg, plan.scenario
    table = dict(sc.imu if sc.imu is not None else parse_imu_table({}))
    dt_ = np.dtype(cfg.dtype)
    if cfg.attitude == AttitudeModel.MAHONY:
        ip = imu_params(table, cfg.dt, dt_)
        return Params(imu=ip, phi=None, q=None, s0=None, att=attitude_params(table, dt_))
    phi, q, s0 = gust_coefficients((table["tilt_std"],) * 3, table["tilt_tau"], cfg.dt)
    return Params(
        imu=imu_params(table, cfg.dt, dt_),
        phi=dt_.type(phi),
        q=np.asarray(q, dt_),
        s0=np.asarray(s0, dt_),
    )


def draw(cfg: StepConfig, real, ks):
    """Normals of samples ``ks`` of the batch ``real``: ``(len(ks), 12, N)`` IMU and ``(len(ks), 3, N)`` attitude
    error (``None`` with the estimator)."""
    tilt = None if cfg.attitude == AttitudeModel.MAHONY else threefry.normals(real.key_a, ks, 3)
    return threefry.normals(real.key_i, ks, 2 * N_CHANNELS), tilt


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """Turn-on biases and the stationary attitude error at ``k = 0`` (the estimator: started by :func:`measure` at
    ``k = 0`` from its first readings; a level placeholder until then)."""
    P, real, x0 = ctx.P.imu, ctx.real, sig.x
    dtype = x0.dtype
    n0 = jax.random.normal(real.key_i, (N_CHANNELS,), dtype=jnp.float32).astype(dtype)
    stuck = jnp.zeros((ctx.cfg.n_faults,), dtype) if ctx.cfg.n_faults else None
    if ctx.cfg.attitude == AttitudeModel.MAHONY:
        att = attitude.AttState(q=jnp.zeros((4,), dtype).at[0].set(1.0), b=jnp.zeros((3,), dtype))
        return State(bias=turn_on(P.imu, n0), tilt=None, R_hat=None, att=att, stuck=stuck), sig
    e0 = jax.random.normal(real.key_a, (3,), dtype=jnp.float32).astype(dtype)
    tilt = P.s0 * e0
    return State(bias=turn_on(P.imu, n0), tilt=tilt, R_hat=rotation(x0[3:6] + tilt), stuck=stuck), sig


def measure(
    cfg: StepConfig, st: State, P: Params, x, x_next, nimu, k=None, psi_m=None, faults=None, t=None
) -> tuple[State, Any, Any, Any, Any]:
    """The next IMU state, the measured input ``[a_m (3,), omega_m]`` of the kinematic filters, the estimated
    attitude's change ``dR = R(att_hat_{k+1}) R(att_hat_k)^T`` (the filters carry the accelerometer bias in body
    axes: its world-frame estimate turns with the vehicle), ``R(att_hat_k)`` and the fault slots' signals ``(F,)``
    on the IMU's channels (``None`` without ``faults``).  ``k`` and the yaw reading ``psi_m``: the estimator's
    (``attitude = "mahony"``, :func:`estimate`); ``faults`` (:class:`lpvjax.sim.faults.FaultParams`) at sample ``k``,
    time ``t``: the slots on the IMU's channels (targets ``p .. p+5``) added to the measurement every later stage
    reads."""
    n_k, n_e = nimu
    dt = cfg.dt
    dtp = x.dtype
    a = (x_next[6:9] - x[6:9]) / dt
    f_b = specific_force(a, x[3:6], cfg.params.g)
    bias, y = measurement(P.imu, st.bias, f_b, x[9:12], n_k)
    f_slots, stuck = None, st.stuck
    if faults is not None:
        onehot = target_onehot(faults, N_CHANNELS, cfg.p, dtp)  # (F, 6)
        y_s = onehot @ y
        # a stuck-at slot with its onset at the first sample holds the first reading
        f_slots, stuck = fault_values(faults, k, t, y_s, jnp.where(k == 0, y_s, st.stuck))
        y = y + f_slots @ onehot
    g3 = jnp.stack([0.0, 0.0, cfg.params.g]).astype(dtp)
    w_m = (x_next[3] - x[3]) / dt + (y[5] - x[11])
    if cfg.attitude == AttitudeModel.MAHONY:
        att, R_hat, R_next = estimate(cfg, P.att, st.att, y, a, k, psi_m, st.bias[3:])
        tilt = None
    else:
        R_hat = st.R_hat  # rotation(x[3:6] + st.tilt)
        tilt = P.phi * st.tilt + P.q * n_e.astype(dtp)
        R_next, att = rotation(x_next[3:6] + tilt), None
    a_m = R_hat @ y[:3] + g3
    new = State(bias=bias, tilt=tilt, R_hat=None if att is not None else R_next, att=att, stuck=stuck)
    return new, jnp.concatenate([a_m, w_m[None]]), R_next @ R_hat.T, R_hat, f_slots


def estimate(cfg: StepConfig, P: attitude.AttParams, st: attitude.AttState, y, a, k, psi_m, gyro_bias=None):
    """The estimator at sample ``k``: ``(state at k + 1, R_hat_k, R_hat_{k+1})`` after its update with the
    measurement ``y = [f_m, omega_m]`` and the yaw reading ``psi_m``; at ``k = 0`` it starts from them
    (:func:`lpvjax.sim.blocks.attitude.initial`; with ``aligned``, its bias from the IMU's gyro bias
    ``gyro_bias``).  ``a``: the world acceleration of the compensation."""
    start = attitude.initial(y[:3], psi_m)
    if gyro_bias is not None:
        start = start._replace(b=P.aligned * gyro_bias)
    st = jax.tree_util.tree_map(lambda s0, s: jnp.where(k == 0, s0, s), start, st)
    new = attitude.update(P, st, y[3:], y[:3], psi_m, cfg.dt, cfg.params.g, a)
    return new, attitude.quat_rotation(st.q), attitude.quat_rotation(new.q)


def update(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The IMU over the plant's step ``x_k -> x_{k+1}``: the kinematic filters' input and attitude change, and
    with ``attitude = "mahony"`` the estimator's error ``att_err`` at sample ``k`` (its yaw reading: the loop's
    yaw sensor, ``y_raw``)."""
    cfg = ctx.cfg
    faults = ctx.real.faults if cfg.n_faults else None
    mahony = cfg.attitude == AttitudeModel.MAHONY
    psi_m = sig.y_raw[cfg.psi_sensor] if mahony else None
    new, u_m, dR, R_hat, f_imu = measure(
        cfg, st, ctx.P.imu, sig.x, sig.x_next, ctx.draws[NAME], ctx.k, psi_m, faults, ctx.t
    )
    sig = sig._replace(u_m=u_m, dR=dR)
    if (
        faults is not None and f_imu is not None
    ):  # the IMU slots' signals replace what the sensors block wrote for them
        on_imu = (faults.sensor >= cfg.p) & (faults.sensor < cfg.p + N_CHANNELS)
        sig = sig._replace(f=jnp.where(on_imu, f_imu, sig.f))
    if mahony:
        sig = sig._replace(att_err=attitude.error(R_hat, sig.x[3:6]))
    return new, sig


STAGE = Stage(NAME, update)
