"""Threshold tuning to a per-flight false-alarm target (conformal quantiles of fault-free peaks), and its check.

With the alarm rule ``ppeak > threshold``, a residual alarms in a window at threshold ``c`` iff its
persistent peak over that window exceeds ``c``; so thresholds at *any* level follow exactly from the
fault-free flights' persistent peaks, without re-simulating.

Two guarantees are offered.  By default (``confidence=None``) the threshold is the ``m``-th largest of
``n`` fault-free peaks with ``m = floor(α (n + 1))``: a fresh flight exceeds it with probability
``m / (n + 1) <= α`` *on average over tuning runs* (the realized FAR of one tuning run is above the target
about half the time).  With ``confidence = c`` the rank is chosen as a distribution-free upper tolerance
bound (Wilks): the true exceedance probability ``U`` of the ``k``-th largest is ``Beta(k, n + 1 - k)``
distributed, and ``k`` is the largest rank with ``P(U <= α) = P(Binomial(n, α) >= k) >= c``, so that the
realized FAR is at most the target with probability ``>= c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats as _st

from ...checks import check_int
from ...choices import Correction
from ...errors import ConfigError
from .. import stats
from .isolation import fault_free_rows, ok_rows
from .names import CORRECTIONS

__all__ = [
    "CORRECTIONS",
    "per_residual_alpha",
    "check_far",
    "check_confidence",
    "required_runs",
    "check_enough_runs",
    "TuneResult",
    "flight_ppeak",
    "guarantee_text",
    "thresholds_from_peaks",
    "tune_thresholds",
    "false_alarms",
    "validate_far",
    "far_verdict",
    "VERDICTS",
]

#: Validation verdicts of :func:`validate_far`.
VERDICTS = ("pass", "fail", "undersized", "inconclusive")


def per_residual_alpha(far: float, p: int, correction: str = Correction.SIDAK) -> float:
    """Per-residual false-alarm level for a per-flight target over ``p`` residuals.

    ``"sidak"``: ``1 - (1 - far)^(1/p)`` (exact for independent residuals);
    ``"bonferroni"``: ``far / p`` (valid for any dependence, slightly more
    conservative).  ``"joint"`` starts from Šidák and then calibrates one
    common scale on the empirical maximum (see :func:`tune_thresholds`).
    """
    check_far(far)
    if correction not in CORRECTIONS:
        raise ConfigError(f"correction: unknown {correction!r}; use one of {', '.join(CORRECTIONS)}")
    if correction == Correction.BONFERRONI:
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


def check_confidence(confidence: float | None) -> float | None:
    """``None`` (FAR on target on average) or a confidence in (0, 1) that the realized FAR is <= target."""
    if confidence is None:
        return None
    try:
        c = float(confidence)
    except (TypeError, ValueError):
        raise ConfigError(f"confidence: must be a number in (0, 1), e.g. 0.95, got {confidence!r}") from None
    if not 0.0 < c < 1.0:
        raise ConfigError(f"confidence: must be in (0, 1), e.g. 0.95, got {confidence}")
    return c


def guarantee_text(far: float, confidence: float | None) -> str:
    """The false-alarm guarantee in words (recorded in results and threshold files)."""
    if confidence is None:
        return "on average"
    return f"FAR <= {far:g} with {100 * confidence:g} % confidence"


def _mean_rank(n: int, a: float) -> int:
    # A fresh exchangeable value exceeds the m-th largest of n with probability m / (n + 1) <= a
    return int(math.floor(a * (n + 1)))


def _tolerance_rank(n: int, a: float, c: float) -> int:
    """Largest rank ``k`` with ``P(Binomial(n, a) >= k) >= c`` (0 if none): the k-th largest of ``n`` is an
    upper tolerance bound, its exceedance probability ``Beta(k, n + 1 - k)`` being ``<= a`` with probability c."""
    k = max(0, int(_st.binom.ppf(1.0 - c, n, a)) + 1)
    while k > 0 and _st.binom.sf(k - 1, n, a) < c:
        k -= 1
    while k < n and _st.binom.sf(k, n, a) >= c:
        k += 1
    return k


def _split(n: int, correction: str, confidence: float | None) -> int:
    """Runs that set the per-residual step: all of them, except for the joint step with a confidence, whose
    normalization uses the first half and whose calibration the second (see :func:`tune_thresholds`)."""
    return n // 2 if correction == Correction.JOINT and confidence is not None else n


def _ranks(n: int, far: float, p: int, correction: str, confidence: float | None) -> tuple[int, int | None]:
    """(per-residual rank, joint rank or None) for ``n`` runs."""
    a = per_residual_alpha(far, p, correction)
    if correction == Correction.JOINT:
        # the per-residual Šidák step only normalizes; the guarantee comes from the joint (max-ratio) step
        n1 = _split(n, correction, confidence)
        joint = _mean_rank(n, far) if confidence is None else _tolerance_rank(n - n1, far, confidence)
        return _mean_rank(n1, a), joint
    if confidence is None:
        return _mean_rank(n, a), None
    # every residual's bound at once with probability >= confidence (union bound over the p residuals)
    return _tolerance_rank(n, a, 1.0 - (1.0 - confidence) / p), None


def required_runs(
    far: float,
    p: int,
    correction: str = Correction.SIDAK,
    min_exceed: int = 5,
    confidence: float | None = None,
) -> int:
    """Fault-free runs needed to tune: every threshold rests on at least ``min_exceed`` peaks.

    The smallest ``n`` whose ranks (``m = floor(α (n + 1))``, or the
    tolerance rank with ``confidence``) are all ``>= min_exceed``: for
    ``"joint"`` the joint step (the per-residual Šidák step, a normalization whose scale the joint step
    recalibrates, needs only rank ``>= 1``); about
    ``min_exceed / α - 1`` runs by default.  With rank ``m`` there are ``m``
    training runs at or above the threshold (``m - 1`` strictly above it).
    """
    far = check_far(far)
    min_exceed = check_int(min_exceed, "min_exceed")
    confidence = check_confidence(confidence)
    hi = max(1, int(math.ceil(min_exceed / per_residual_alpha(far, p, correction))))
    while not _enough(hi, far, p, correction, min_exceed, confidence):  # ranks grow with n
        hi *= 2
    lo = 0
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if _enough(mid, far, p, correction, min_exceed, confidence) else (mid, hi)
    return hi


def _enough(n: int, far: float, p: int, correction: str, min_exceed: int, confidence: float | None) -> bool:
    m, mj = _ranks(n, far, p, correction, confidence)
    if mj is None:
        return m >= min_exceed
    # joint: the per-residual step only normalizes the residuals (its scale is recalibrated), so it needs a
    # proper order statistic (m >= 1, never the column minimum); the joint step sets the level itself
    return m >= 1 and mj >= min_exceed


def check_enough_runs(
    n: int, far: float, p: int, correction: str, min_exceed: int = 5, confidence: float | None = None
) -> None:
    """Raise a ConfigError saying how many runs are needed when ``n`` fault-free runs are too few."""
    far = check_far(far)
    min_exceed = check_int(min_exceed, "min_exceed")
    confidence = check_confidence(confidence)
    if not _enough(n, far, p, correction, min_exceed, confidence):
        need = required_runs(far, p, correction, min_exceed, confidence)
        mode = "" if confidence is None else f" with {100 * confidence:g} % confidence"
        raise ConfigError(
            f"n: {n} fault-free runs are too few to tune a per-flight false-alarm target of {far:g}{mode} "
            f"over {p} residuals ({correction}); need at least {need} (>= {min_exceed} runs at or above each "
            "threshold)"
        )


@dataclass
class TuneResult:
    """Tuned thresholds and how they were obtained (``exceedances``: the rank of the order statistic used,
    i.e. the training runs at or above each threshold; ``guarantee``: the FAR promise in words)."""

    thresholds: np.ndarray
    far_target: float
    correction: str
    alpha_per_residual: float
    n_used: int
    exceedances: int
    expected_far: float
    info: dict = field(default_factory=dict)
    confidence: float | None = None
    guarantee: str = "on average"


def _kth_largest(v: np.ndarray, k: int) -> float:
    if k < 1 or k > v.size:
        raise ConfigError(f"n: rank {k} of {v.size} fault-free runs is no order statistic; tune on more runs")
    return float(np.partition(v, v.size - k)[v.size - k])


def flight_ppeak(result: Any) -> np.ndarray:
    """(N, p) persistent peaks over the whole evaluated flight ``[eval_start, T]``: the larger of the pre and
    post windows (a window that is empty, e.g. the post window of an unsplit flight, is NaN and ignored)."""
    pre, post = np.asarray(result.peaks.ppeak_pre, float), np.asarray(result.peaks.ppeak_post, float)
    return np.fmax(pre, post)


def _check_peaks(v: np.ndarray) -> None:
    n = v.shape[0]
    for k in range(v.shape[1]):
        col = v[:, k]
        if np.isnan(col).any():
            raise ConfigError(
                f"residual r{k}: {int(np.isnan(col).sum())} of {n} fault-free ok flights have a NaN "
                "peak; an ok flight must have finite peaks (a bug upstream, in the simulator or table)"
            )
        if np.isinf(col).any():
            raise ConfigError(
                f"residual r{k}: {int(np.isinf(col).sum())} of {n} fault-free ok flights have an "
                "infinite peak; a diverging flight must be flagged (status) and left out, not tuned on"
            )
        if not np.any(col != 0):
            raise ConfigError(
                f"residual r{k}: every fault-free peak is 0; a residual that never moves cannot be "
                "tuned (check the design's residual or drop it)"
            )


def thresholds_from_peaks(
    v,
    far: float,
    correction: str = Correction.SIDAK,
    min_exceed: int = 5,
    confidence: float | None = None,
) -> TuneResult:
    """Thresholds from an ``(n, p)`` array of fault-free persistent peaks (the core of :func:`tune_thresholds`).

    Raises
    ------
    ConfigError
        Too few runs, a NaN or infinite peak, a residual whose peaks are all
        0 (or whose threshold would be 0), bad target/correction/confidence.
    """
    far = check_far(far)
    confidence = check_confidence(confidence)
    v = np.asarray(v, float)
    if v.ndim != 2 or v.shape[1] < 1:
        raise ConfigError(f"peaks: need an (n, p) array of fault-free peaks, got shape {v.shape}")
    n, p = v.shape
    check_enough_runs(n, far, p, correction, min_exceed, confidence)
    _check_peaks(v)
    alpha = per_residual_alpha(far, p, correction)
    m, mj = _ranks(n, far, p, correction, confidence)
    if m < 1 or (mj is not None and mj < 1):  # rank 0 would pick the column minimum
        raise ConfigError(f"n: {n} fault-free runs give rank {min(m, mj or m)} < 1; tune on more runs")
    n1 = _split(n, correction, confidence)
    thr = np.array([_kth_largest(v[:n1, k], m) for k in range(p)])
    zero = np.flatnonzero(thr <= 0)
    if zero.size:
        raise ConfigError(
            f"residual r{zero[0]}: its threshold (rank {m} of {n1} fault-free peaks) is 0; "
            "tune on more runs or check the residual"
        )
    info: dict = {}
    if mj is not None:
        cal = v[n1:] if n1 < n else v  # confidence: calibrated on runs apart from the normalization
        s = np.max(cal / thr[None, :], axis=1)
        scale = _kth_largest(s, mj)
        if n1 < n:
            info["split"] = {"normalization_runs": n1, "calibration_runs": n - n1}
        thr = thr * scale
        info["joint_scale"] = scale
        m = mj
    exceed = int(np.sum(np.any(v > thr[None, :], axis=1)))
    # expected per-flight FAR on fresh runs (the mean of Beta(m, n + 1 - m)): nearly exact for "joint" (its
    # normalization is estimated on the same runs); for Šidák/Bonferroni the per-residual rate combined as if
    # independent (an upper bound under positive dependence)
    e = m / (n - n1 + 1) if n1 < n else m / (n + 1)
    expected = e if correction == Correction.JOINT else 1.0 - (1.0 - e) ** p
    info |= {
        "training_far": exceed / n,
        "training_false_alarms": exceed,
        "rank": m,
        "guarantee": guarantee_text(far, confidence),
    }
    if confidence is not None:
        # P(true FAR <= target) that the chosen rank achieves (>= confidence): P(Beta(m, n + 1 - m) <= level),
        # for Šidák/Bonferroni over all p residuals at once by the union bound
        if correction == Correction.JOINT:
            info["confidence_achieved"] = float(_st.binom.sf(m - 1, n - n1, far))
        else:
            info["confidence_achieved"] = float(1.0 - p * _st.binom.cdf(m - 1, n, alpha))
    return TuneResult(
        thr,
        far,
        correction,
        float(alpha),
        n,
        m,
        float(expected),
        info,
        confidence,
        guarantee_text(far, confidence),
    )


def tune_thresholds(
    result: Any,
    far: float,
    correction: str = Correction.SIDAK,
    min_exceed: int = 5,
    confidence: float | None = None,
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
        Every threshold must rest on at least this many fault-free peaks:
        at least ``min_exceed`` runs at or above it (``min_exceed - 1``
        strictly above, as the alarm rule is ``>``); fewer runs raise
        :class:`ConfigError` saying how many are needed.
    confidence : float, optional
        ``None`` (default): the realized FAR is on target *on average* over
        tuning runs.  A value such as 0.95: the rank is the Wilks tolerance
        rank, so that the realized per-flight FAR is ``<= far`` with at
        least this probability (for ``"joint"`` on the joint max-ratio step;
        for Šidák/Bonferroni on every residual at once, each at confidence
        ``1 - (1 - confidence) / p``).  Needs more runs and gives higher
        thresholds.  For ``"joint"`` the Šidák normalization is then set on
        the first half of the runs and the joint scale calibrated on the
        second half: the max ratios of the runs that set the normalization
        are not exchangeable with a fresh flight's, and calibrating on them
        breaks the tolerance bound (measured: the realized FAR exceeded the
        target in 9 % of tuning runs at confidence 0.95).

    Returns
    -------
    TuneResult
        With alarm rule ``ppeak > threshold``, threshold ``τ_k`` is the
        ``m``-th largest fault-free peak of residual ``k`` with
        ``m = floor(α (n + 1))`` (or the tolerance rank); by
        exchangeability a fresh run exceeds it with probability
        ``m / (n + 1) <= α`` on average, while ``m − 1`` training runs
        exceed it (ties have probability zero, except in the joint step:
        the runs that set the normalization have a max ratio of exactly 1,
        and a tie there leaves fewer above, which is conservative).  ``guarantee`` and
        ``info["guarantee"]`` say which promise holds.

    Raises
    ------
    ConfigError
        Too few runs (any rank below ``min_exceed``), NaN or infinite peaks
        of ok flights, a residual that is identically 0, bad arguments.
    """
    table = result.table
    sel = fault_free_rows(table) & ok_rows(table)
    return thresholds_from_peaks(flight_ppeak(result)[sel], far, correction, min_exceed, confidence)


def false_alarms(result: Any, thresholds) -> np.ndarray:
    """Per-realization false alarm (any residual's pre-onset peak above its threshold; for fault-free
    realizations the peak over the whole flight, before or after its split)."""
    v = np.where(
        fault_free_rows(result.table)[:, None],
        flight_ppeak(result),
        np.asarray(result.peaks.ppeak_pre, float),
    )
    thr = np.asarray(thresholds, float)
    if thr.shape != (v.shape[1],):
        raise ConfigError(f"thresholds: {thr.size} values for {v.shape[1]} residuals")
    return np.any(v > thr[None, :], axis=1)


def validate_far(result: Any, thresholds, far: float, level: float = 0.95, method: str = "wilson") -> dict:
    """Held-out check of tuned thresholds on fresh fault-free runs.

    The criterion is one-sided: the thresholds pass when the one-sided
    upper confidence bound (at ``level``) of the held-out per-flight FAR is
    ``<= far``, i.e. "FAR <= target" holds with confidence ``level``
    (:func:`lpvjax.evaluate.stats.one_sided_bounds`).

    Returns
    -------
    dict
        ``n``, ``false_alarms``, ``far`` (achieved), ``lo``, ``hi`` (the
        two-sided interval at ``level``), ``upper``/``lower`` (one-sided
        bounds at ``level``), ``verdict``:

        * ``"pass"``: ``upper <= far`` (``confidence_far_le_target`` true);
        * ``"fail"``: ``lower > far`` (the FAR is above the target with
          confidence ``level``);
        * ``"undersized"``: neither, and ``n < n_min`` so that even zero
          false alarms could not pass (``n_min`` =
          :func:`~lpvjax.evaluate.stats.n_for_zero_events`);
        * ``"inconclusive"``: neither, with enough runs for a pass.

        Also ``passed``, ``undersized``, ``n_min``, ``contains_target`` and
        ``not_above_target`` (the two-sided interval's reading), ``level``
        and ``method``.
    """
    far = check_far(far)
    table = result.table
    sel = fault_free_rows(table) & ok_rows(table)
    fa = false_alarms(result, thresholds)[sel]
    return far_verdict(int(fa.sum()), int(fa.size), far, level, method)


def far_verdict(k: int, n: int, far: float, level: float = 0.95, method: str = "wilson") -> dict:
    """The validation block of :func:`validate_far` from ``k`` flights with a false alarm out of ``n``."""
    far = check_far(far)
    est, lo, hi = (float(x) for x in stats.proportion_interval(k, n, level, method))
    lower, upper = (float(x) for x in stats.one_sided_bounds(k, n, level, method))
    n_min = stats.n_for_zero_events(far, level, method)
    undersized = n < n_min
    verdict = (
        "pass" if upper <= far else "fail" if lower > far else "undersized" if undersized else "inconclusive"
    )
    return {
        "n": int(n),
        "false_alarms": int(k),
        "far": est,
        "lo": lo,
        "hi": hi,
        "target": far,
        "lower": lower,
        "upper": upper,
        "verdict": verdict,
        "passed": verdict == "pass",
        "confidence_far_le_target": bool(upper <= far),
        "undersized": bool(undersized),
        "n_min": int(n_min),
        "contains_target": bool(lo <= far <= hi),
        "not_above_target": bool(lo <= far),
        "level": level,
        "method": method,
    }
