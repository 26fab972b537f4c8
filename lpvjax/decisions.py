"""Detection and isolation decisions, threshold tuning, ROC and minimum detectable fault.

Inputs are the simulator's :class:`~lpvjax.simulate.SimResult` (see
``docs/interfaces.md``): the per-realization ``table`` and the ``alarms``
arrays.  Persistence (an alarm needs ``k`` consecutive samples above the
threshold) is already folded into those arrays by the simulator, and the
``r{k}_ppeak_pre`` / ``r{k}_ppeak_post`` columns hold the largest threshold
that would still raise the persistent alarm, so decisions at *any* threshold
vector follow exactly from them: residual ``k`` alarms in a window iff
``ppeak > threshold``.

Decision codes of ``isolated``: a sensor index ``0..p-1``; ``NONE = -1``
(no residual alarmed after onset); ``UNKNOWN = -2`` (the signature matches
no column, or several identical columns, of the incidence matrix — never a
guess).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from . import stats
from .errors import ConfigError

__all__ = [
    "NONE",
    "UNKNOWN",
    "CORRECTIONS",
    "n_residuals",
    "ppeak",
    "flight_ppeak",
    "match_signature",
    "isolate",
    "decide",
    "per_residual_alpha",
    "required_runs",
    "TuneResult",
    "tune_thresholds",
    "false_alarms",
    "validate_far",
    "scores",
    "roc_from_scores",
    "roc_from_alarms",
    "auc_trapezoid",
    "minimum_detectable",
]

NONE = -1
UNKNOWN = -2
CORRECTIONS = ("sidak", "bonferroni", "joint")


# ---------------------------------------------------------------- helpers


def n_residuals(table: pd.DataFrame) -> int:
    """Number of residuals ``p`` from the ``r{k}_ppeak_pre`` columns of a table."""
    p = 0
    while f"r{p}_ppeak_pre" in table.columns:
        p += 1
    if p == 0:
        raise ConfigError("table: no r{k}_ppeak_pre columns (not a SimResult table?)")
    return p


def ppeak(table: pd.DataFrame, which: str = "pre") -> np.ndarray:
    """Stack ``r{k}_ppeak_{which}`` into an (N, p) array."""
    p = n_residuals(table)
    return np.column_stack([table[f"r{k}_ppeak_{which}"].to_numpy(float) for k in range(p)])


def flight_ppeak(table: pd.DataFrame) -> np.ndarray:
    """(N, p) persistent peaks over the whole evaluated flight ``[eval_start, T]``: the larger of the pre
    and post windows; with no (finite) onset, e.g. the tuning flights, the pre window is the whole flight."""
    pre, post = ppeak(table, "pre"), ppeak(table, "post")
    split = np.isfinite(table["onset"].to_numpy(float)) if "onset" in table.columns else np.zeros(len(table), bool)
    return np.where(split[:, None] & ~np.isnan(post), np.fmax(pre, post), pre)


def _ok(table: pd.DataFrame) -> np.ndarray:
    return (table["status"].to_numpy() == "ok") if "status" in table.columns else np.ones(len(table), bool)


def _fault_free(table: pd.DataFrame) -> np.ndarray:
    return table["fault_sensor"].to_numpy() < 0


def _incidence(incidence, p: int) -> np.ndarray:
    inc = np.asarray(incidence)
    if inc.shape != (p, p):
        raise ConfigError(f"incidence: expected shape ({p}, {p}) for {p} residuals, got {inc.shape}")
    return inc.astype(bool)


# -------------------------------------------------------------- isolation


def match_signature(signature: Sequence[bool], incidence) -> int:
    """Match one signature against the incidence matrix columns.

    Parameters
    ----------
    signature : sequence of bool, length p
        Which residuals alarmed.
    incidence : array_like (p, p)
        ``[r, k] = 1`` when residual r responds to a fault on sensor k.

    Returns
    -------
    int
        Sensor index for a unique exact match, :data:`NONE` when nothing
        alarmed, :data:`UNKNOWN` otherwise.
    """
    s = np.asarray(signature, bool)[None, :]
    return int(isolate_signatures(s, incidence)[0])


def isolate_signatures(sig: np.ndarray, incidence) -> np.ndarray:
    """Vectorised :func:`match_signature` over an (N, p) boolean array."""
    sig = np.asarray(sig, bool)
    inc = _incidence(incidence, sig.shape[1])
    eq = np.all(sig[:, :, None] == inc[None, :, :], axis=1)  # (N, p sensors)
    nmatch = eq.sum(axis=1)
    out = np.where(nmatch == 1, np.argmax(eq, axis=1), UNKNOWN)
    return np.where(sig.any(axis=1), out, NONE).astype(int)


def isolate(first_post: np.ndarray, incidence, window: float) -> tuple[np.ndarray, np.ndarray]:
    """Isolate from first post-onset alarm times.

    Parameters
    ----------
    first_post : ndarray (N, p)
        First alarm time of each residual at or after onset (``inf`` if never).
    incidence : array_like (p, p)
    window : float
        Decision window (s): residuals whose first alarm falls within
        ``window`` after the earliest one form the signature.

    Returns
    -------
    isolated : ndarray (N,) int
    signature : ndarray (N, p) bool
    """
    if not (window >= 0 and math.isfinite(window)):
        raise ConfigError(f"window: decision window must be a finite number >= 0 s, got {window}")
    fp = np.asarray(first_post, float)
    t1 = fp.min(axis=1, keepdims=True)
    sig = np.isfinite(fp) & (fp <= t1 + window)
    return isolate_signatures(sig, incidence), sig


def decide(
    result: Any,
    threshold_column: int = 0,
    incidence=None,
    window: float = 2.0,
) -> pd.DataFrame:
    """Per-realization decisions at one threshold column of a SimResult.

    Parameters
    ----------
    result : SimResult
        Has ``table``, ``alarms`` (``first_alarm_pre``/``first_alarm_post``
        of shape (N, p, J)) and ``meta``.
    threshold_column : int
        Which threshold vector ``alarms["thresholds"][:, j]`` to decide at.
    incidence : array_like (p, p), optional
        The design's incidence matrix; defaults to ``result.meta["incidence"]``.
    window : float
        Isolation decision window (s) after the first post-onset alarm.

    Returns
    -------
    DataFrame
        A copy of ``result.table`` with ``false_alarm`` (any alarm in
        ``[eval_start, onset)``; for fault-free realizations any alarm in
        ``[eval_start, T]``, pre or post, whatever their onset), ``detected`` (any alarm in ``[onset, T]``
        of a faulty realization), ``detection_time`` (s, first alarm at or
        after onset, NaN when none), ``detection_delay`` (time minus onset),
        ``isolated`` (see module doc) and ``signature`` (e.g. ``"1101"``).
        Realizations whose status is not ``"ok"`` get no alarms.
    """
    table = result.table
    al = result.alarms
    pre = np.asarray(al["first_alarm_pre"], float)
    post = np.asarray(al["first_alarm_post"], float)
    if pre.ndim != 3 or pre.shape[0] != len(table):
        raise ConfigError(f"alarms: first_alarm_pre has shape {pre.shape}, expected (N={len(table)}, p, J)")
    J = pre.shape[2]
    if not -J <= threshold_column < J:
        raise ConfigError(f"threshold_column: {threshold_column} out of range for {J} threshold columns")
    if incidence is None:
        incidence = (getattr(result, "meta", {}) or {}).get("incidence")
        if incidence is None:
            raise ConfigError("incidence: pass the design's incidence matrix (design.arrays['incidence'])")
    ok = _ok(table)
    faulty = ~_fault_free(table)
    fpre = np.where(ok[:, None], pre[:, :, threshold_column], np.inf)
    fpost = np.where((ok & faulty)[:, None], post[:, :, threshold_column], np.inf)
    # a fault-free flight split at an onset (a sweep's fault-free twin) false-alarms anywhere in [eval_start, T]
    split = np.isfinite(table["onset"].to_numpy(float)) if "onset" in table.columns else np.zeros(len(table), bool)
    free_post = np.where((ok & ~faulty & split)[:, None], post[:, :, threshold_column], np.inf)
    iso, sig = isolate(fpost, incidence, window)
    t_det = fpost.min(axis=1)
    out = table.copy()
    out["false_alarm"] = np.isfinite(fpre).any(axis=1) | np.isfinite(free_post).any(axis=1)
    out["detected"] = np.isfinite(t_det)
    out["detection_time"] = np.where(np.isfinite(t_det), t_det, np.nan)
    out["detection_delay"] = out["detection_time"] - table["onset"].to_numpy(float)
    out["isolated"] = iso
    out["signature"] = ["".join("1" if b else "0" for b in row) for row in sig]
    return out


# ------------------------------------------------------- threshold tuning


def per_residual_alpha(far: float, p: int, correction: str = "sidak") -> float:
    """Per-residual false-alarm level for a per-flight target over ``p`` residuals.

    ``"sidak"``: ``1 - (1 - far)^(1/p)`` (exact for independent residuals);
    ``"bonferroni"``: ``far / p`` (valid for any dependence, slightly more
    conservative).  ``"joint"`` starts from Šidák and then calibrates one
    common scale on the empirical maximum (see :func:`tune_thresholds`).
    """
    _check_far(far)
    if correction not in CORRECTIONS:
        raise ConfigError(f"correction: unknown {correction!r}; use one of {', '.join(CORRECTIONS)}")
    if correction == "bonferroni":
        return far / p
    return 1.0 - (1.0 - far) ** (1.0 / p)


def _check_far(far: float) -> float:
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
    a = _check_far(far) if correction == "joint" else per_residual_alpha(far, p, correction)
    return int(math.ceil(min_exceed / a - 1e-9))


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


def tune_thresholds(
    table: pd.DataFrame,
    far: float,
    correction: str = "sidak",
    min_exceed: int = 5,
) -> TuneResult:
    """Thresholds per residual from fault-free runs for a per-flight false-alarm target.

    Parameters
    ----------
    table : DataFrame
        SimResult table; only fault-free (``fault_sensor < 0``), ``ok`` rows
        are used.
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
    far = _check_far(far)
    sel = _fault_free(table) & _ok(table)
    v = flight_ppeak(table.loc[sel])  # onset = inf (tuning flights): the pre window is the whole flight
    n, p = v.shape
    need = required_runs(far, p, correction, min_exceed)
    if n < need:
        raise ConfigError(
            f"n: {n} fault-free runs are too few to tune a per-flight false-alarm target of {far:g} "
            f"over {p} residuals ({correction}); need at least {need} (>= {min_exceed} runs above each threshold)")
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


def false_alarms(table: pd.DataFrame, thresholds) -> np.ndarray:
    """Per-realization false alarm (any residual's pre-onset peak above its threshold; for fault-free
    realizations the peak over the whole flight, pre or post onset)."""
    v = np.where(_fault_free(table)[:, None], flight_ppeak(table), ppeak(table, "pre"))
    thr = np.asarray(thresholds, float)
    if thr.shape != (v.shape[1],):
        raise ConfigError(f"thresholds: {thr.size} values for {v.shape[1]} residuals")
    return np.any(v > thr[None, :], axis=1)


def validate_far(
    table: pd.DataFrame, thresholds, far: float, level: float = 0.95, method: str = "wilson"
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
    far = _check_far(far)
    sel = _fault_free(table) & _ok(table)
    fa = false_alarms(table.loc[sel], thresholds)
    k, n = int(fa.sum()), int(fa.size)
    est, lo, hi = (float(x) for x in stats.proportion_interval(k, n, level, method))
    return {"n": n, "false_alarms": k, "far": est, "lo": lo, "hi": hi, "target": far,
            "contains_target": bool(lo <= far <= hi), "not_above_target": bool(lo <= far),
            "level": level, "method": method}


# --------------------------------------------------------------------- ROC


def scores(table: pd.DataFrame, thresholds) -> tuple[np.ndarray, np.ndarray]:
    """Normalised detection scores ``max_k ppeak_k / τ_k`` before and after onset.

    A flight alarms at threshold vector ``s · τ`` iff its score exceeds ``s``,
    so one score per realization gives the exact ROC over the scale ``s``.
    For a ROC compare scores over the *same* window: the post-onset scores of
    faulty flights against the post-onset scores of fault-free flights split
    at the same onset (a sweep's fault-free twin); a whole-flight fault-free
    score covers a longer window, is larger, and biases the AUC low.
    """
    thr = np.asarray(thresholds, float)
    pre, post = ppeak(table, "pre"), ppeak(table, "post")
    if thr.shape != (pre.shape[1],):
        raise ConfigError(f"thresholds: {thr.size} values for {pre.shape[1]} residuals")
    with np.errstate(invalid="ignore"):
        return np.nanmax(pre / thr, axis=1, initial=-np.inf), np.nanmax(post / thr, axis=1, initial=-np.inf)


def roc_from_scores(free_scores, faulty_scores, grid: Iterable[float] | None = None) -> tuple[pd.DataFrame, float]:
    """ROC curve and exact AUC from fault-free and faulty scores.

    Parameters
    ----------
    free_scores : array_like
        Scores of fault-free flights over the same window as ``faulty_scores``
        (post-onset scores of fault-free flights split at the same onset).
    faulty_scores : array_like
        Post-onset scores of faulty flights.
    grid : iterable of float, optional
        Threshold scales; default: every distinct score (the full curve).

    Returns
    -------
    curve : DataFrame
        ``scale``, ``fpr``, ``tpr`` sorted by increasing ``fpr``, starting
        at (0, 0) and ending at (1, 1).
    auc : float
        ``P(faulty > free) + ½ P(tie)``, the Mann–Whitney statistic / (n0 n1).
    """
    f0 = np.asarray(free_scores, float)
    f1 = np.asarray(faulty_scores, float)
    f0, f1 = f0[~np.isnan(f0)], f1[~np.isnan(f1)]
    if f0.size == 0 or f1.size == 0:
        return pd.DataFrame({"scale": [], "fpr": [], "tpr": []}), math.nan
    g = np.unique(np.concatenate([f0, f1])) if grid is None else np.asarray(list(grid), float)
    fpr = (f0[None, :] > g[:, None]).mean(axis=1)
    tpr = (f1[None, :] > g[:, None]).mean(axis=1)
    curve = pd.DataFrame({"scale": np.r_[np.inf, g, -np.inf], "fpr": np.r_[0.0, fpr, 1.0],
                          "tpr": np.r_[0.0, tpr, 1.0]})
    curve = curve.sort_values(["fpr", "tpr"], kind="stable").reset_index(drop=True)
    ranks = rankdata(np.concatenate([f0, f1]))  # midranks: ties count one half
    auc = (ranks[f0.size:].sum() - f1.size * (f1.size + 1) / 2) / (f0.size * f1.size)
    return curve, float(auc)


def roc_from_alarms(free_alarms, faulty_alarms) -> tuple[pd.DataFrame, float]:
    """ROC over the simulator's recorded threshold columns.

    Parameters
    ----------
    free_alarms : array_like (N0, J) bool
        Whether each fault-free flight alarmed (any residual) at threshold
        column j over the same window as the faulty flights (after the same
        onset).
    faulty_alarms : array_like (N1, J) bool
        Whether each faulty flight alarmed after onset at column j.

    Returns
    -------
    curve : DataFrame
        ``column``, ``fpr``, ``tpr`` (plus the (0,0)/(1,1) end points, column −1).
    auc : float
        Trapezoid area under the grid curve (a lower bound resolution-wise).
    """
    a0 = np.asarray(free_alarms, bool)
    a1 = np.asarray(faulty_alarms, bool)
    fpr = a0.mean(axis=0) if a0.size else np.full(a1.shape[1], np.nan)
    tpr = a1.mean(axis=0) if a1.size else np.full(a0.shape[1], np.nan)
    J = fpr.size
    curve = pd.DataFrame({"column": np.r_[-1, np.arange(J), -1], "fpr": np.r_[0.0, fpr, 1.0],
                          "tpr": np.r_[0.0, tpr, 1.0]})
    curve = curve.sort_values(["fpr", "tpr"], kind="stable").reset_index(drop=True)
    return curve, auc_trapezoid(curve["fpr"], curve["tpr"])


def auc_trapezoid(fpr, tpr) -> float:
    """Trapezoid area under a ROC curve given points sorted by fpr."""
    x = np.asarray(fpr, float)
    y = np.asarray(tpr, float)
    if x.size < 2 or np.any(np.isnan(x)) or np.any(np.isnan(y)):
        return math.nan
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2.0))


# --------------------------------------------------- minimum detectable fault


def minimum_detectable(
    cells: pd.DataFrame,
    target: float = 0.95,
    by: Sequence[str] = ("fault_sensor", "fault_type"),
    level: float = 0.95,
    method: str = "wilson",
) -> pd.DataFrame:
    """Minimum detectable fault per group from detection counts per magnitude.

    Parameters
    ----------
    cells : DataFrame
        One row per magnitude: the ``by`` columns, ``magnitude``,
        ``detected`` (count) and ``n`` (valid faulty realizations).
    target : float
        Required detection rate.
    by : sequence of str
        Grouping columns.

    Returns
    -------
    DataFrame
        Per group: ``mdf`` — the smallest |magnitude| from which the
        observed detection rate stays ≥ target at every larger magnitude of
        the grid (robust to one noisy cell); ``mdf_lo`` — the same with the
        interval's upper bound (the smallest magnitude that might reach the
        target); ``mdf_hi`` — with the lower bound (from here on the target
        is reached with confidence).  NaN where never reached on the grid.
        A magnitude with ``n == 0`` (no valid realization) never counts as
        reaching the target.
    """
    if not 0.0 < target < 1.0:
        raise ConfigError(f"target: detection-rate target must be in (0, 1), got {target}")
    rows = []
    by = list(by)
    for key, g in cells.groupby(by, sort=True, dropna=False):
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        rate, lo, hi = stats.proportion_interval(g["detected"].to_numpy(float), g["n"].to_numpy(float),
                                                 level, method)
        mags = g["_m"].to_numpy(float)

        def first_from(ok: np.ndarray) -> float:
            # smallest magnitude from which ok holds at every larger grid point
            tail = np.flip(np.cumprod(np.flip(ok.astype(int)))).astype(bool)
            return float(mags[np.argmax(tail)]) if tail.any() else math.nan

        # a magnitude with no valid realization (all diverged/non-finite) supports nothing, not even
        # through its vacuous [0, 1] interval
        has = g["n"].to_numpy(float) > 0
        key = key if isinstance(key, tuple) else (key,)
        rows.append(dict(zip(by, key)) | {
            "target": target, "mdf": first_from(has & (np.nan_to_num(rate) >= target)),
            "mdf_lo": first_from(has & (hi >= target)), "mdf_hi": first_from(has & (lo >= target)),
            "max_magnitude": float(mags.max()) if mags.size else math.nan})
    return pd.DataFrame(rows)
