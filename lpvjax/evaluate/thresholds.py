"""Threshold tuning to a per-flight false-alarm target (conformal quantiles of fault-free peaks), and its check.

With the alarm rule ``ppeak > threshold``, a residual alarms in a window at threshold ``c`` iff its
persistent peak over that window exceeds ``c``; so thresholds at *any* level follow exactly from the
fault-free flights' persistent peaks, without re-simulating.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from . import stats
from .isolation import fault_free_rows, ok_rows

__all__ = ["CORRECTIONS", "per_residual_alpha", "check_far", "required_runs", "check_enough_runs", "TuneResult", "flight_ppeak",
           "tune_thresholds", "false_alarms", "validate_far"]

CORRECTIONS = ("sidak", "bonferroni", "joint")


def per_residual_alpha(far: float, p: int, correction: str = "sidak") -> float:
    """Per-residual false-alarm level for a per-flight target over ``p`` residuals.

    ``"sidak"``: ``1 - (1 - far)^(1/p)`` (exact for independent residuals);
    ``"bonferroni"``: ``far / p`` (valid for any dependence, slightly more
    conservative).  ``"joint"`` starts from Šidák and then calibrates one
    common scale on the empirical maximum (see :func:`tune_thresholds`).
    """
    check_far(far)
    if correction not in CORRECTIONS:
        raise ConfigError(f"correction: unknown {correction!r}; use one of {', '.join(CORRECTIONS)}")
    if correction == "bonferroni":
        return far / p
    return 1.0 - (1.0 - far) ** (1.0 / p)


def check_far(far: float) -> float:
    try:
        far = float(far)
    except (TypeError, ValueError):
        raise ConfigError(f"far: false-alarm target must be a number in (0, 1), got {far!r}") from None
    if not 0.0 < far < 1.0:
        raise ConfigError(f"far: false-alarm target must be in (0, 1), got {far}")
    return far


def required_runs(far: float, p: int, correction: str = "sidak", min_exceed: int = 5) -> int:
    """Fault-free runs needed to tune: at least ``min_exceed`` runs above each threshold.

    The empirical (1 − α) quantile rests on the ``floor(α (n + 1))`` largest
    peaks; with fewer than a handful of them it is mostly noise, so
    ``n >= ceil(min_exceed / α)`` (α the per-residual level; the per-flight
    target for ``"joint"``, whose final calibration is on the maximum).
    """
    a = check_far(far) if correction == "joint" else per_residual_alpha(far, p, correction)
    return int(math.ceil(min_exceed / a - 1e-9))


def check_enough_runs(n: int, far: float, p: int, correction: str, min_exceed: int = 5) -> None:
    """Raise a ConfigError saying how many runs are needed when ``n`` fault-free runs are too few."""
    need = required_runs(far, p, correction, min_exceed)
    if n < need:
        raise ConfigError(
            f"n: {n} fault-free runs are too few to tune a per-flight false-alarm target of {far:g} "
            f"over {p} residuals ({correction}); need at least {need} (>= {min_exceed} runs above each threshold)")


@dataclass
class TuneResult:
    """Tuned thresholds and how they were obtained."""

    thresholds: np.ndarray
    far_target: float
    correction: str
    alpha_per_residual: float
    n_used: int
    exceedances: int
    expected_far: float
    info: dict = field(default_factory=dict)


def _kth_largest(v: np.ndarray, k: int) -> float:
    # A fresh exchangeable value exceeds the k-th largest of n iff it ranks among
    # the top k of all n + 1, which has probability k / (n + 1).
    return float(np.sort(v)[::-1][k - 1])


def flight_ppeak(result: Any) -> np.ndarray:
    """(N, p) persistent peaks over the whole evaluated flight ``[eval_start, T]``: the larger of the pre and
    post windows (a window that is empty, e.g. the post window of an unsplit flight, is NaN and ignored)."""
    pre, post = np.asarray(result.peaks.ppeak_pre, float), np.asarray(result.peaks.ppeak_post, float)
    return np.fmax(pre, post)


def tune_thresholds(
    result: Any,
    far: float,
    correction: str = "sidak",
    min_exceed: int = 5,
) -> TuneResult:
    """Thresholds per residual from fault-free runs for a per-flight false-alarm target.

    Parameters
    ----------
    result : SimResult
        Only its fault-free (``fault_sensor < 0``), ``ok`` realizations are used.
    far : float
        Target probability of at least one false alarm per flight, in (0, 1).
    correction : {"sidak", "bonferroni", "joint"}
        Correction for the number ``p`` of residuals (a flight alarms when
        any residual does).  Šidák and Bonferroni set each residual at level
        α; both are conservative when residuals are positively correlated
        (they share the disturbance).  ``"joint"`` rescales the Šidák
        thresholds by one common factor so that the empirical per-flight
        rate itself hits the target.
    min_exceed : int
        Minimum number of fault-free runs above each threshold; fewer
        raises :class:`ConfigError` saying how many runs are needed.

    Returns
    -------
    TuneResult
        With alarm rule ``ppeak > threshold``, threshold ``τ_k`` is the
        ``m``-th largest fault-free peak of residual ``k`` with
        ``m = floor(α (n + 1))``; by exchangeability a fresh run exceeds it
        with probability ``m / (n + 1) <= α`` (the conformal argument; ties
        have probability zero), while ``m − 1`` training runs exceed it.
    """
    far = check_far(far)
    table = result.table
    sel = fault_free_rows(table) & ok_rows(table)
    v = flight_ppeak(result)[sel]
    n, p = v.shape
    check_enough_runs(n, far, p, correction, min_exceed)
    alpha = per_residual_alpha(far, p, correction)
    # m-th largest with m = floor(alpha (n+1)); the alarm rule is ">" so m-1 runs exceed it
    m = int(math.floor(alpha * (n + 1)))
    thr = np.array([_kth_largest(v[:, k], m) for k in range(p)])
    info: dict = {}
    if correction == "joint":
        mj = int(math.floor(far * (n + 1)))
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.max(v / thr[None, :], axis=1)
        scale = _kth_largest(s, mj)
        thr = thr * scale
        info["joint_scale"] = scale
        m = mj
    exceed = int(np.sum(np.any(v > thr[None, :], axis=1)))
    # expected per-flight FAR on fresh runs: exact for "joint"; for Šidák/Bonferroni
    # the per-residual bound combined as if independent (an upper bound under positive dependence)
    expected = m / (n + 1) if correction == "joint" else 1.0 - (1.0 - m / (n + 1)) ** p
    return TuneResult(thr, far, correction, float(alpha), n, m, float(expected),
                      info | {"training_far": exceed / n, "training_false_alarms": exceed})


def false_alarms(result: Any, thresholds) -> np.ndarray:
    """Per-realization false alarm (any residual's pre-onset peak above its threshold; for fault-free
    realizations the peak over the whole flight, before or after its split)."""
    v = np.where(fault_free_rows(result.table)[:, None], flight_ppeak(result),
                 np.asarray(result.peaks.ppeak_pre, float))
    thr = np.asarray(thresholds, float)
    if thr.shape != (v.shape[1],):
        raise ConfigError(f"thresholds: {thr.size} values for {v.shape[1]} residuals")
    return np.any(v > thr[None, :], axis=1)


def validate_far(
    result: Any, thresholds, far: float, level: float = 0.95, method: str = "wilson"
) -> dict:
    """Held-out check of tuned thresholds on fresh fault-free runs.

    Returns
    -------
    dict
        ``n``, ``false_alarms``, ``far`` (achieved), ``lo``, ``hi``,
        ``contains_target`` (the target lies in the interval: the
        validation criterion), ``not_above_target`` (``lo <= target``) and
        ``level``/``method``.
    """
    far = check_far(far)
    table = result.table
    sel = fault_free_rows(table) & ok_rows(table)
    fa = false_alarms(result, thresholds)[sel]
    k, n = int(fa.sum()), int(fa.size)
    est, lo, hi = (float(x) for x in stats.proportion_interval(k, n, level, method))
    return {"n": n, "false_alarms": k, "far": est, "lo": lo, "hi": hi, "target": far,
            "contains_target": bool(lo <= far <= hi), "not_above_target": bool(lo <= far),
            "level": level, "method": method}
