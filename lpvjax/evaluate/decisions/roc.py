"""ROC curves and AUC: exact (from normalised scores) and over the recorded threshold columns."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from ...errors import ConfigError
from .points import CELL_KEYS

__all__ = [
    "scores",
    "roc_from_scores",
    "roc_from_alarms",
    "auc_trapezoid",
    "roc_tables",
    "FREE_KEYS",
    "same_value",
]

#: A faulty cell's fault-free twin: same design, persistence, disturbance, thresholds, onset and detector (its
#: flights are split at the onset, so its post-onset peaks are the negatives over the positives' window; the
#: detectors of a sweep score the same flights, each with its own statistic, so each has its own negatives).
FREE_KEYS = ["design", "onset", "persistence", "disturbance", "threshold_scale", "variant", "detector"]


def same_value(a: pd.Series, b) -> pd.Series:
    # equality that treats NaN == NaN (disturbance NaN means "scenario default")
    if isinstance(b, float) and math.isnan(b):
        return a.isna()
    return a == b


def scores(result: Any, thresholds) -> tuple[np.ndarray, np.ndarray]:
    """Normalised detection scores ``max_k ppeak_k / τ_k`` before and after onset.

    A flight alarms at threshold vector ``s · τ`` iff its score exceeds ``s``,
    so one score per realization gives the exact ROC over the scale ``s``.
    For a ROC compare scores over the *same* window: the post-onset scores of
    faulty flights against the post-onset scores of fault-free flights split
    at the same time (``split``); a whole-flight fault-free
    score covers a longer window, is larger, and biases the AUC low.
    """
    thr = np.asarray(thresholds, float)
    pre, post = np.asarray(result.peaks.ppeak_pre, float), np.asarray(result.peaks.ppeak_post, float)
    if thr.shape != (pre.shape[1],):
        raise ConfigError(f"thresholds: {thr.size} values for {pre.shape[1]} residuals")
    with np.errstate(invalid="ignore"):
        return np.nanmax(pre / thr, axis=1, initial=-np.inf), np.nanmax(post / thr, axis=1, initial=-np.inf)


def roc_from_scores(
    free_scores, faulty_scores, grid: Iterable[float] | None = None
) -> tuple[pd.DataFrame, float]:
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
    curve = pd.DataFrame(
        {"scale": np.r_[np.inf, g, -np.inf], "fpr": np.r_[0.0, fpr, 1.0], "tpr": np.r_[0.0, tpr, 1.0]}
    )
    curve = curve.sort_values(["fpr", "tpr"], kind="stable").reset_index(drop=True)
    ranks = rankdata(np.concatenate([f0, f1]))  # midranks: ties count one half
    auc = (ranks[f0.size :].sum() - f1.size * (f1.size + 1) / 2) / (f0.size * f1.size)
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
    curve = pd.DataFrame(
        {"column": np.r_[-1, np.arange(J), -1], "fpr": np.r_[0.0, fpr, 1.0], "tpr": np.r_[0.0, tpr, 1.0]}
    )
    curve = curve.sort_values(["fpr", "tpr"], kind="stable").reset_index(drop=True)
    return curve, auc_trapezoid(curve["fpr"], curve["tpr"])


def auc_trapezoid(fpr, tpr) -> float:
    """Trapezoid area under a ROC curve given points sorted by fpr."""
    x = np.asarray(fpr, float)
    y = np.asarray(tpr, float)
    if x.size < 2 or np.any(np.isnan(x)) or np.any(np.isnan(y)):
        return math.nan
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2.0))


def roc_tables(decided: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """ROC curves and AUCs per faulty cell against its fault-free twin, over the same window.

    Positives: the faulty flights' post-onset scores (peak over ``[onset, T]``); negatives: the
    twin's post-onset scores, over the same ``[onset, T]`` (the twin is split at the cell's onset).  Both
    sides: any residual, the whole post window, whatever happened before onset -- a discrimination
    measure of the residual peaks over one window, not the detection rule of
    :func:`lpvjax.evaluate.decisions.isolation.decide` (which sets pre-alarmed flights apart and counts only new
    alarms of the residuals that respond to the fault).  The false-positive rate is the probability that
    a fault-free flight alarms in ``[onset, T]``, not a per-flight false-alarm rate over ``[eval_start, T]``.

    Returns
    -------
    curves : DataFrame
        ``*CELL_KEYS, source ("exact"|"grid"), fpr, tpr``.
    aucs : DataFrame
        Tidy metric rows ``auc`` (exact, from the normalised scores), ``auc_grid`` (trapezoid over the
        recorded threshold columns) and the tuned operating point (threshold scale 1: a flight alarms
        iff its score exceeds 1) ``roc_op_fpr`` / ``roc_op_tpr`` (``count`` of ``n`` flights).
    """
    v = decided[decided["status"] == "ok"]
    free = v[v["fault_sensor"] < 0]
    faulty = v[v["fault_sensor"] >= 0]
    jcols = sorted((c for c in v.columns if c.startswith("post_c")), key=lambda c: int(c[6:]))
    curves, rows = [], []
    for key, g in faulty.groupby(CELL_KEYS, sort=True, dropna=False):
        kd: dict[str, Any] = dict(zip(CELL_KEYS, key))  # the cell's keys, any column type
        sel = np.ones(len(free), bool)
        for k in FREE_KEYS:
            sel &= same_value(free[k], kd[k]).to_numpy()
        f0 = free.loc[sel]
        if f0.empty:
            continue
        c, auc = roc_from_scores(f0["score_post"], g["score_post"])
        curves.append(c[["fpr", "tpr"]].assign(source="exact", **kd))
        rows.append(
            kd
            | {
                "metric": "auc",
                "value": auc,
                "lo": math.nan,
                "hi": math.nan,
                "count": math.nan,
                "n": float(len(g) + len(f0)),
            }
        )
        for name, sc in (("roc_op_fpr", f0["score_post"]), ("roc_op_tpr", g["score_post"])):
            k = int((sc.to_numpy(float) > 1.0).sum())
            rows.append(
                kd
                | {
                    "metric": name,
                    "value": k / len(sc),
                    "lo": math.nan,
                    "hi": math.nan,
                    "count": float(k),
                    "n": float(len(sc)),
                }
            )
        if jcols:
            cg, ag = roc_from_alarms(f0[jcols].to_numpy(bool), g[jcols].to_numpy(bool))
            curves.append(cg[["fpr", "tpr"]].assign(source="grid", **kd))
            rows.append(
                kd
                | {
                    "metric": "auc_grid",
                    "value": ag,
                    "lo": math.nan,
                    "hi": math.nan,
                    "count": math.nan,
                    "n": float(len(g) + len(f0)),
                }
            )
    cv = (
        pd.concat(curves, ignore_index=True)
        if curves
        else pd.DataFrame(columns=CELL_KEYS + ["source", "fpr", "tpr"])
    )
    return cv, pd.DataFrame(rows)
