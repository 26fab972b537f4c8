"""Sensor faults (paper Eq. 33): ``y = C x + D_d d + D_f f``.

A realization carries a fixed number ``F`` of fault *slots* (``F`` is static,
a slot of type ``"none"`` is empty); every other fault parameter is a traced
array, so a sweep over magnitudes, onsets, types or sensors never
recompiles.  ``D_f`` is the one-hot column of the faulty sensor: each slot
adds ``f_s(t)`` to one entry of ``y``.

Fault signals (``t`` is the sample time, ``t_on`` the onset; a slot is
*active* on the samples ``k`` with ``k_on <= k < k_end``, see
:func:`onset_step`; ``y_s`` is the sensor's fault-free value
``x[sensor] + D_d d + noise``):

============  ==========================================  =====================================
type          ``f_s(t)`` while active                     parameters
============  ==========================================  =====================================
none          0                                           --
bias          ``a``                                       ``magnitude`` a (sensor units)
drift         ``a (t - t_on)``                            ``magnitude`` a (units/s)
sinusoid      ``a sin(2 pi f_hz (t - t_on))``             ``magnitude`` a >= 0, ``frequency`` > 0
stuck         ``y_s(k_on - 1) - y_s(t)`` (holds the last  --
              fault-free value before onset)
gain          ``a y_s(t)``  (reads ``(1 + a) y_s``)       ``magnitude`` a >= -1
intermittent  ``a`` when ``frac(f_hz (t - t_on)) < duty``  ``magnitude`` a, ``frequency`` > 0,
              else 0                                      ``duty`` in (0, 1]
============  ==========================================  =====================================

**Fault targets.**  A slot's ``sensor`` is an index into the design's sensors (``0 .. p-1``) or, for a design
whose residuals read the IMU (``residuals = "imu"``), into its IMU channels after them (:data:`IMU_TARGETS`,
``p .. p+5``: specific force ``x, y, z`` in m/s^2 then rates ``p, q, r`` in rad/s, body axes).  An IMU slot adds
``f_s(t)`` to that channel of the IMU's measurement, before the attitude estimator and the kinematic filters read
it (:mod:`lpvjax.sim.blocks.imu`); ``y_s`` is then the channel's fault-free measurement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..checks import sensor_index
from ..choices import FaultType, values
from ..errors import ConfigError

#: Fault type names; the code of a type is its index.
FAULT_TYPES: tuple[str, ...] = values(FaultType)
FAULT_CODE: dict[str, int] = {name: i for i, name in enumerate(FAULT_TYPES)}
NONE, BIAS, DRIFT, SINUSOID, STUCK, GAIN, INTERMITTENT = range(len(FAULT_TYPES))

#: The IMU channels a fault can target (after the design's sensors): accelerometer x, y, z, gyro x, y, z.
IMU_TARGETS: tuple[str, ...] = ("imu.ax", "imu.ay", "imu.az", "imu.gx", "imu.gy", "imu.gz")


def fault_targets(sensors: Sequence[str], reads_imu: bool) -> list[str]:
    """What a fault slot can target, in index order: the design's ``sensors``, then :data:`IMU_TARGETS` when the
    design's residuals read the IMU (``reads_imu``)."""
    return list(sensors) + (list(IMU_TARGETS) if reads_imu else [])


def target_index(v: Any, targets: Sequence[str], field: str) -> int:
    """:func:`lpvjax.checks.sensor_index` over the fault ``targets``, naming the design an IMU fault needs."""
    if isinstance(v, str) and v in IMU_TARGETS and v not in targets:
        raise ConfigError(
            f"{field}: {v!r} is an IMU channel, and this design's residuals do not read the IMU; "
            "use a design with residuals = 'imu'"
        )
    return sensor_index(v, targets, field)


def target_name(k: int, sensors: Sequence[str]) -> str:
    """The name of fault target ``k`` of a design with ``sensors`` (:func:`fault_targets`; ``"none"`` for a code
    below 0, as a fault-free flight's)."""
    k = int(k)
    if k < 0:
        return "none"
    if k < len(sensors):
        return str(sensors[k])
    if k - len(sensors) < len(IMU_TARGETS):
        return IMU_TARGETS[k - len(sensors)]
    return f"target {k}"


#: Samples are compared with onset/end times with this relative slack (in steps),
#: so that ``onset = 45.0`` with ``dt = 0.01`` is sample 4500 whatever the rounding.
STEP_SLACK = 1e-6


def onset_step(t: np.ndarray | float, dt: float, n_steps: int) -> np.ndarray:
    """First sample index ``k`` with ``k dt >= t`` (``n_steps + 1`` for ``inf``).

    ``k = ceil(t / dt - 1e-6)``, clipped to ``[0, n_steps + 1]``.
    """
    t = np.asarray(t, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        k = np.where(np.isfinite(t), np.ceil(t / dt - STEP_SLACK), n_steps + 1)
    return np.clip(k, 0, n_steps + 1).astype(np.int32)


class FaultParams(NamedTuple):
    """Fault slots of one realization (shape ``(F,)`` each), or of a batch (``(N, F)``).

    ``k_on``/``k_end`` are the sample indices of :func:`onset_step`; ``onset``
    is kept in seconds for the ramp and sinusoid phases.
    """

    type: Any
    sensor: Any
    k_on: Any
    k_end: Any
    onset: Any
    magnitude: Any
    frequency: Any
    duty: Any


FIELDS = ("type", "sensor", "onset", "end", "magnitude", "frequency", "duty")


def check_fault_arrays(
    f: dict[str, np.ndarray], n_sensors: int, horizon: float, eval_start: float, field: str = "faults"
) -> None:
    """Validate a batch of fault slots (arrays ``(N, F)``) with one-line errors naming the field (and slot)."""
    typ = np.asarray(f["type"])
    if typ.ndim == 2 and typ.shape[1] > 1:
        for i in range(typ.shape[1]):
            _check_slot(
                {k: np.asarray(v)[:, i : i + 1] for k, v in f.items() if np.ndim(v) == 2},
                n_sensors,
                horizon,
                eval_start,
                f"{field}[{i}]",
            )
        return
    _check_slot(
        f, n_sensors, horizon, eval_start, f"{field}[0]" if typ.ndim == 2 and typ.shape[1] == 1 else field
    )


def _check_slot(
    f: dict[str, np.ndarray], n_sensors: int, horizon: float, eval_start: float, field: str
) -> None:
    typ = np.asarray(f["type"])
    if np.any((typ < 0) | (typ >= len(FAULT_TYPES))):
        raise ConfigError(f"{field}.type: unknown fault type; choose from {', '.join(FAULT_TYPES)}")
    active = typ != NONE
    if not active.any():
        return
    sensor = np.asarray(f["sensor"])
    bad = active & ((sensor < 0) | (sensor >= n_sensors))
    if bad.any():
        raise ConfigError(
            f"{field}.sensor: sensor index {int(sensor[bad].flat[0])} does not exist "
            f"(the design has {n_sensors} fault targets, 0-based: its sensors, then with residuals 'imu' "
            "its IMU's channels)"
        )
    onset = np.asarray(f["onset"], float)
    end = np.asarray(f["end"], float)
    mag = np.asarray(f["magnitude"], float)
    freq = np.asarray(f["frequency"], float)
    duty = np.asarray(f["duty"], float)
    for name, v in (("onset", onset), ("end", end), ("magnitude", mag), ("frequency", freq), ("duty", duty)):
        if np.any(np.isnan(v[active])):
            raise ConfigError(f"{field}.{name} must be a number, got NaN")
    if np.any(~np.isfinite(onset[active])):
        raise ConfigError(f"{field}.onset must be finite for a fault of type other than 'none'")
    if np.any(onset[active] < eval_start - 1e-12):
        raise ConfigError(
            f"{field}.onset {float(onset[active].min()):g} s is before eval_start {eval_start:g} s "
            "(initial residual transients would count as detections); lower eval_start"
        )
    if np.any(onset[active] >= horizon):
        raise ConfigError(
            f"{field}.onset {float(onset[active].max()):g} s is not before the horizon {horizon:g} s"
        )
    if np.any(end[active] <= onset[active]):
        raise ConfigError(f"{field}.end must be after onset")
    if np.any(~np.isfinite(mag[active])):
        raise ConfigError(f"{field}.magnitude must be finite")
    neg_amp = active & (typ == SINUSOID) & (mag < 0)
    if neg_amp.any():
        raise ConfigError(
            f"{field}.magnitude: a sinusoid amplitude must be >= 0, got {float(mag[neg_amp].min()):g}"
        )
    bad_gain = active & (typ == GAIN) & (mag < -1)
    if bad_gain.any():
        raise ConfigError(
            f"{field}.magnitude: a gain fault reads (1 + magnitude) y, magnitude must be >= -1, "
            f"got {float(mag[bad_gain].min()):g}"
        )
    needs_f = active & ((typ == SINUSOID) | (typ == INTERMITTENT))
    if np.any(needs_f & ~(freq > 0)) or np.any(needs_f & ~np.isfinite(freq)):
        raise ConfigError(
            f"{field}.frequency must be a finite number > 0 (Hz) for sinusoid and intermittent faults"
        )
    bad_duty = active & (typ == INTERMITTENT) & ~((duty > 0) & (duty <= 1))
    if bad_duty.any():
        raise ConfigError(f"{field}.duty must be in (0, 1] for an intermittent fault")


def to_params(f: dict[str, np.ndarray], dt: float, n_steps: int, dtype) -> FaultParams:
    """Convert validated fault arrays (``(N, F)``) to :class:`FaultParams` (NumPy, ready for JAX)."""
    typ = np.asarray(f["type"], np.int32)
    active = typ != NONE
    onset = np.where(active, np.asarray(f["onset"], float), np.inf)
    end = np.where(active, np.asarray(f["end"], float), np.inf)
    return FaultParams(
        type=typ,
        sensor=np.where(active, np.asarray(f["sensor"]), -1).astype(np.int32),
        k_on=onset_step(onset, dt, n_steps),
        k_end=onset_step(end, dt, n_steps),
        onset=np.where(active, onset, 0.0).astype(dtype),
        magnitude=np.asarray(f["magnitude"], float).astype(dtype),
        frequency=np.asarray(f["frequency"], float).astype(dtype),
        duty=np.asarray(f["duty"], float).astype(dtype),
    )


def fault_values(fp: FaultParams, k, t, y_clean_s, stuck):
    """Additive fault value of every slot at sample ``k`` (one realization).

    Parameters
    ----------
    fp : FaultParams
        Slots, arrays of shape ``(F,)``.
    k : int array
        Sample index; ``t = k dt`` its time.
    y_clean_s : array (F,)
        Fault-free value of each slot's sensor at this sample.
    stuck : array (F,)
        Value held by a stuck-at fault (the last pre-onset fault-free value).

    Returns
    -------
    f : array (F,)
        ``f_s(t)`` of each slot (0 when inactive).
    stuck : array (F,)
        Updated held value (tracks ``y_clean_s`` until onset).
    """
    before = k < fp.k_on
    stuck = jnp.where(before, y_clean_s, stuck)
    active = (k >= fp.k_on) & (k < fp.k_end)
    tau = t - fp.onset
    two_pi = 2.0 * math.pi
    phase = fp.frequency * tau
    a = fp.magnitude
    typ = fp.type
    val = jnp.where(typ == BIAS, a, 0.0)
    val = jnp.where(typ == DRIFT, a * tau, val)
    val = jnp.where(typ == SINUSOID, a * jnp.sin(two_pi * phase), val)
    val = jnp.where(typ == STUCK, stuck - y_clean_s, val)
    val = jnp.where(typ == GAIN, a * y_clean_s, val)
    val = jnp.where(typ == INTERMITTENT, jnp.where(phase - jnp.floor(phase) < fp.duty, a, 0.0), val)
    return jnp.where(active, val, 0.0), stuck


def target_onehot(fp: FaultParams, n: int, first: int = 0, dtype=None):
    """``D_f^T (F, n)``: row ``i`` one-hot at slot ``i``'s target among the ``n`` targets from index ``first``
    (zero for a slot on another target)."""
    return (fp.sensor[:, None] == first + jnp.arange(n)[None, :]).astype(dtype)


def apply_faults(fp: FaultParams, k, t, y_clean, stuck, first: int = 0):
    """Eq. 33 for one realization: ``y = y_clean + D_f f`` with ``D_f`` one-hot per slot.

    ``y_clean`` holds the targets ``first .. first + len(y_clean) - 1`` (the design's sensors from 0, the IMU's
    channels from ``p``); the slots on other targets leave it unchanged.  Every slot sees the fault-free
    ``y_clean`` (faults on the same target add up).  Returns ``(y, f_slots, stuck)``.
    """
    onehot = target_onehot(fp, y_clean.shape[-1], first, y_clean.dtype)  # (F, n), D_f^T
    y_s = onehot @ y_clean
    f, stuck = fault_values(fp, k, t, y_s, stuck)
    return y_clean + f @ onehot, f, stuck
