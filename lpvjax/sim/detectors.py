"""Detection statistics: the GOS residual norms (the paper's scheme) and two textbook baselines.

Every detector turns one sample into a ``(p,)`` statistic that the streaming evaluation
(:mod:`lpvjax.sim.residuals`) treats like the residual norms: P-persistent alarms over a threshold grid,
peaks, first alarms.  So the thresholds of every detector are tuned to the same false-alarm rate by the
same code, and its detection rate and delay are scored on the same flights (common random numbers).

* ``"gos"``: ``||r^k||`` of the Generalized Observer Scheme (Eq. 34-35).
* ``"innovation"``: the main observer's normalized output error (innovation)
  ``nu_j = (y_j - C_j x_hat) / s_j`` with ``x_hat = z + T2 y`` (Eq. 6-7) and ``s_j`` its fault-free RMS
  (calibrated on fault-free flights); the statistic is ``|nu_j|``.  Its square is the per-measurement
  normalized innovation squared (NIS, chi^2 with 1 degree of freedom for a Gaussian innovation), and
  ``|nu_j| > gamma`` is the innovation gate of PX4 EKF2 and ArduPilot EKF3, whose *test ratio*
  ``nu_j^2 / gamma^2`` alarms above 1 (their defaults: ``gamma = 5`` standard deviations for position and
  height, PX4 ``EKF2_GPS_P_GATE`` / ``EKF2_BARO_GATE`` = 5, ArduPilot ``EK3_POS_I_GATE`` / ``EK3_HGT_I_GATE``
  = 500, in percent of a standard deviation; heading ``EKF2_HDG_GATE`` = 2.6, ``EK3_YAW_I_GATE`` = 300).
* ``"cusum"``: a one-sided CUSUM per residual norm, ``g_k = max(0, g_{k-1} + (r_k - mu_0) / sigma_0 - nu)``
  from the evaluation start (``g = 0`` before it), with the fault-free mean and standard deviation
  ``mu_0, sigma_0`` of each norm (calibrated) and the drift ``nu`` (default 0.5: tuned to a shift of one
  standard deviation, Page 1954); the alarm is ``g_k > h``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..choices import Detector
from ..errors import ConfigError

__all__ = [
    "DETECTORS",
    "CALIBRATED",
    "DEFAULT_DRIFT",
    "TEXTBOOK_GATE",
    "statistic",
    "calibrate",
    "check_calibration",
    "MOMENT_COLUMNS",
]

#: Per-flight moment columns of a result table (pre window, per sensor name): mean residual norm, mean square
#: residual norm, mean square innovation.
MOMENT_COLUMNS = ("cal_rmean", "cal_rsq", "cal_isq")

DETECTORS = ("gos", "innovation", "cusum")
#: Detectors whose statistic needs fault-free calibration (the GOS tuning run's moments).
CALIBRATED = ("innovation", "cusum")
#: CUSUM drift nu (in fault-free standard deviations of the residual norm).
DEFAULT_DRIFT = 0.5
#: The textbook innovation gate (standard deviations) of PX4 EKF2 / ArduPilot EKF3 for position and height.
TEXTBOOK_GATE = 5.0


def statistic(code, r, innov, cus, active, mu, scale, drift):
    """``(stat, cus_next)`` of one sample.

    Every statistic is computed and the detector's is selected, so the detector is a traced choice: a sweep
    over detectors reuses one compiled simulator (the innovation is computed anyway, for the calibration
    moments; the CUSUM update is a few elementwise operations).

    Parameters
    ----------
    code : int32 array
        Index of the detector in :data:`DETECTORS` (traced).
    r : array (p,)
        GOS residual norms (Eq. 35).
    innov : array (p,)
        Main observer's output error ``y - C x_hat``.
    cus : array (p,)
        CUSUM state before this sample.
    active : bool array
        The sample is evaluated (``k >= k_start``); the CUSUM restarts from 0 before.
    mu, scale : arrays (p,)
        Calibration: ``mu_0`` and ``1/sigma_0`` (cusum), ``1/s_j`` (innovation).
    drift : scalar array
        CUSUM drift ``nu``.
    """
    g = jnp.maximum(cus + (r - mu) * scale - drift, 0.0)
    g = jnp.where(active, g, jnp.zeros_like(g))
    stat = jnp.where(code == 0, r, jnp.where(code == 1, jnp.abs(innov) * scale, g))
    return stat, jnp.where(code == 2, g, cus)


def calibrate(table: pd.DataFrame, sensors: Sequence[str]) -> dict[str, list[float]]:
    """The baseline detectors' calibration from fault-free flights (``ok`` rows of a result table).

    Returns ``{"r_mean", "r_std", "innov_rms"}`` (each per sensor): pooled over the flights' pre windows
    (flights of equal length weigh equally), ``r_std`` includes the flight-to-flight spread.

    Raises
    ------
    ConfigError
        No usable fault-free flight.
    """
    ok = table["status"] == "ok"
    if "fault_sensor" in table:
        ok &= table["fault_sensor"] < 0
    if not ok.any() or f"cal_rmean_{sensors[0]}" not in table:
        raise ConfigError(
            "detector calibration needs fault-free flights that completed (with their moment columns)"
        )
    t = table[ok]
    col = lambda c: np.array([t[f"{c}_{s}"].to_numpy(float) for s in sensors]).T  # noqa: E731
    m1, m2, i2 = col("cal_rmean"), col("cal_rsq"), col("cal_isq")
    keep = np.all(np.isfinite(m1) & np.isfinite(m2) & np.isfinite(i2), axis=1)
    mean = m1[keep].mean(axis=0)
    std = np.sqrt(np.maximum(m2[keep].mean(axis=0) - mean**2, 0.0))
    return {
        "r_mean": mean.tolist(),
        "r_std": std.tolist(),
        "innov_rms": np.sqrt(i2[keep].mean(axis=0)).tolist(),
    }


def check_calibration(detector: str, calibration: Any, p: int) -> tuple[np.ndarray, np.ndarray]:
    """``(mu, scale)`` of :func:`statistic` for ``detector`` (one-line errors when the calibration is missing)."""
    if detector == Detector.GOS:
        return np.zeros(p), np.ones(p)
    need = (
        f"detector {detector!r} needs a calibration from fault-free flights (r_mean, r_std, innov_rms: "
        "lpvjax.sim.detectors.calibrate); the GOS thresholds of 'lpvjax tune' record it: "
        f"'lpvjax tune --detector {detector} --calibration GOS_THR.json', then 'lpvjax simulate --thresholds' "
        "with that file"
    )
    if not isinstance(calibration, dict):
        raise ConfigError(need)
    try:
        with np.errstate(divide="ignore"):  # a zero spread is refused below, in one line
            if detector == Detector.INNOVATION:
                rms = np.asarray(calibration["innov_rms"], float).reshape(p)
                mu, scale = np.zeros(p), 1.0 / rms
            else:
                mu = np.asarray(calibration["r_mean"], float).reshape(p)
                scale = 1.0 / np.asarray(calibration["r_std"], float).reshape(p)
    except (KeyError, TypeError, ValueError):
        raise ConfigError(need) from None
    if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
        raise ConfigError(f"detector {detector!r}: the calibration must be finite with positive spreads")
    return mu, scale
