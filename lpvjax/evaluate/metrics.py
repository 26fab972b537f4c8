"""Per-scenario-cell metrics as tidy pandas tables, every rate with its interval.

Input is a *decided* table (:func:`lpvjax.evaluate.isolation.decide`): one row per
realization with ``fault_sensor``, ``fault_type``, ``magnitude``, ``onset``,
``status``, ``false_alarm``, ``detected``, ``detection_delay``, ``isolated``
and the ``track_*`` columns.  A *cell* is one combination of the ``by``
columns (default: fault sensor, fault type, magnitude, plus any sweep
columns the caller adds).

Output of :func:`cell_metrics` is long ("tidy"): one row per cell × metric
with ``value``, ``lo``, ``hi`` (interval bounds; NaN where a metric has
none), ``count`` (numerator, for rates) and ``n`` (denominator / sample size).
Realizations whose ``status`` is not ``"ok"`` (diverged, non-finite) are
excluded from every rate and reported as ``n_diverged`` / ``n_nonfinite``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..errors import ConfigError
from . import stats
from .isolation import NONE, UNKNOWN

__all__ = ["DEFAULT_BY", "cell_metrics", "confusion", "confusion_wide",
           "wide", "claims", "flight_hours", "flight_tracking"]

DEFAULT_BY = ("fault_sensor", "fault_type", "magnitude")
RATE_METRICS = ("detection_rate", "missed_detection_rate", "false_alarm_rate", "isolation_accuracy",
                "correct_isolation_rate", "unknown_rate", "misisolation_rate")


def flight_hours(table: pd.DataFrame, eval_start: float, horizon: float) -> np.ndarray:
    """Hours of evaluated flight exposed to false alarms per realization: ``[eval_start, onset)`` for
    faulty realizations, the whole ``[eval_start, T]`` for fault-free ones (whatever their onset)."""
    onset = table["onset"].to_numpy(float)
    faulty = table["fault_sensor"].to_numpy() >= 0 if "fault_sensor" in table.columns else np.isfinite(onset)
    end = np.minimum(np.where(np.isfinite(onset) & faulty, onset, horizon), horizon)
    return np.maximum(end - eval_start, 0.0) / 3600.0


def flight_tracking(table: pd.DataFrame, output: str, kind: str = "rmse", eval_start: float | None = None,
                    horizon: float | None = None) -> np.ndarray:
    """Tracking error ``kind`` ("rmse" | "peak") of ``output`` over the whole evaluated flight.

    The pre-split value when the flight is not split; for a split flight (``split`` finite, e.g. a
    sweep's fault-free twin) the pre and post windows combined: the larger peak, the RMSE weighted by the window
    lengths (``eval_start``/``horizon`` from the arguments or the table's columns; without them the
    pre-onset value).
    """
    pre = table[f"track_{output}_{kind}_pre"].to_numpy(float)
    pc = f"track_{output}_{kind}_post"
    if pc not in table.columns or "split" not in table.columns:
        return pre
    post = table[pc].to_numpy(float)
    split = np.isfinite(table["split"].to_numpy(float)) & np.isfinite(post)
    if kind == "peak":
        return np.where(split, np.fmax(pre, post), pre)
    es = np.full(len(table), float(eval_start)) if eval_start is not None else (
        table["eval_start"].to_numpy(float) if "eval_start" in table.columns else None)
    hz = np.full(len(table), float(horizon)) if horizon is not None else (
        table["horizon"].to_numpy(float) if "horizon" in table.columns else None)
    if es is None or hz is None:
        return pre
    on = table["split"].to_numpy(float)
    with np.errstate(invalid="ignore"):
        w_pre, w_post = np.clip(on - es, 0, None), np.clip(hz - on, 0, None)
        ms = (w_pre * np.nan_to_num(pre) ** 2 + w_post * post ** 2) / (w_pre + w_post)
    return np.where(split & (w_pre + w_post > 0), np.sqrt(ms), pre)


def _row(metric, value, lo=math.nan, hi=math.nan, count=math.nan, n=math.nan):
    return {"metric": metric, "value": float(value), "lo": float(lo), "hi": float(hi),
            "count": float(count), "n": float(n)}


def _rate(metric, k, n, level, method):
    p, lo, hi = stats.proportion_interval(k, n, level, method)
    return _row(metric, p, lo, hi, k, n)


def cell_metrics(
    decided: pd.DataFrame,
    by: Sequence[str] = DEFAULT_BY,
    level: float = 0.95,
    method: str = "wilson",
    eval_start: float | None = None,
    horizon: float | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    tracked: Sequence[str] = (),
) -> pd.DataFrame:
    """Tidy metrics per cell.

    Parameters
    ----------
    decided : DataFrame
        Output of :func:`lpvjax.evaluate.isolation.decide` (possibly concatenated
        over sweep points, with extra key columns).
    by : sequence of str
        Cell keys.
    level, method
        Interval level and proportion method ("wilson" or "clopper-pearson").
    eval_start, horizon : float, optional
        Evaluation window (s) for the per-hour false-alarm rate; when
        omitted the ``eval_start``/``horizon`` columns are used if present,
        else the per-hour rate is skipped.
    n_boot, seed
        Bootstrap settings for delays and tracking errors.
    tracked : sequence of str
        Tracked outputs (the design's ``tracked``) whose ``track_{s}_*`` columns to summarize.

    Returns
    -------
    DataFrame
        Columns ``*by, metric, value, lo, hi, count, n``.  Metrics: counts
        ``n_total``, ``n_valid``, ``n_diverged``, ``n_nonfinite``; rates
        ``detection_rate``, ``missed_detection_rate`` (faulty cells),
        ``false_alarm_rate`` (per flight), ``false_alarm_per_hour``
        (flights with a false alarm per hour of evaluated pre-onset flight;
        Garwood interval), ``isolation_accuracy`` (correct / detected),
        ``correct_isolation_rate`` (correct / faulty), ``unknown_rate`` and
        ``misisolation_rate`` (/ detected); delays ``delay_median`` and
        ``delay_p90`` (bootstrap intervals), ``delay_mean``, ``delay_p10``,
        ``delay_p25``, ``delay_p75``, ``delay_max``; tracking per output
        ``s``: ``track_{s}_rmse`` and ``track_{s}_peak`` (mean over
        realizations, bootstrap interval; post-onset window for faulty
        cells, the whole evaluated flight for fault-free ones) and for
        faulty cells ``track_{s}_rmse_dev`` / ``track_{s}_peak_dev`` (mean
        within-realization change post − pre onset: the deviation the
        fault causes).
    """
    by = [b for b in by]
    missing = [b for b in by + ["fault_sensor", "status", "false_alarm", "detected"] if b not in decided.columns]
    if missing:
        raise ConfigError(f"decided table: missing column(s) {', '.join(missing)}")
    names = list(tracked)
    out = []
    groups = decided.groupby(by, sort=True, dropna=False) if by else [((), decided)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        base = dict(zip(by, key))
        rows = []
        status = g["status"].to_numpy()
        ok = status == "ok"
        v = g.loc[ok]
        rows += [_row("n_total", len(g), n=len(g)), _row("n_valid", ok.sum(), n=len(g)),
                 _row("n_diverged", np.sum(status == "diverged"), n=len(g)),
                 _row("n_nonfinite", np.sum(status == "nonfinite"), n=len(g))]
        n = len(v)
        faulty = v["fault_sensor"].to_numpy() >= 0
        cell_faulty = bool((g["fault_sensor"].to_numpy() >= 0).any())  # rates reported (n = 0) even if all diverged
        fa = int(v["false_alarm"].sum())
        rows.append(_rate("false_alarm_rate", fa, n, level, method))
        es = eval_start if eval_start is not None else (v["eval_start"].iloc[0] if "eval_start" in v and n else None)
        hz = horizon if horizon is not None else (v["horizon"].iloc[0] if "horizon" in v and n else None)
        if es is not None and hz is not None and n:
            hours = float(flight_hours(v, float(es), float(hz)).sum())
            if hours > 0:
                r, lo, hi = stats.poisson_rate_interval(fa, hours, level)
                rows.append(_row("false_alarm_per_hour", r, lo, hi, fa, hours))
        if cell_faulty:
            vf = v.loc[faulty]
            nf = len(vf)
            det = vf["detected"].to_numpy(bool)
            kd = int(det.sum())
            rows.append(_rate("detection_rate", kd, nf, level, method))
            rows.append(_rate("missed_detection_rate", nf - kd, nf, level, method))
            iso = vf["isolated"].to_numpy(int)
            truth = vf["fault_sensor"].to_numpy(int)
            correct = int(np.sum(det & (iso == truth)))
            unknown = int(np.sum(det & (iso == UNKNOWN)))
            wrong = int(np.sum(det & (iso >= 0) & (iso != truth)))
            rows.append(_rate("isolation_accuracy", correct, kd, level, method))
            rows.append(_rate("correct_isolation_rate", correct, nf, level, method))
            rows.append(_rate("unknown_rate", unknown, kd, level, method))
            rows.append(_rate("misisolation_rate", wrong, kd, level, method))
            # the same flights decided by the other isolation rules of the sweep (lpvjax.evaluate.rules)
            for col in [c for c in vf.columns if c.startswith("isolated_")]:
                ok_r = det & (vf[col].to_numpy(int) == truth)
                rows.append(_rate(f"isolation_accuracy_{col[len('isolated_'):]}", int(ok_r.sum()), kd, level,
                                  method))
            d = vf["detection_delay"].to_numpy(float)
            d = d[np.isfinite(d)]
            for name, st in (("delay_median", "median"), ("delay_p90", "p90")):
                e, lo, hi = stats.bootstrap_ci(d, st, level, n_boot, seed)
                rows.append(_row(name, e, lo, hi, n=d.size))
            for name, q in (("delay_p10", 0.1), ("delay_p25", 0.25), ("delay_p75", 0.75)):
                rows.append(_row(name, np.quantile(d, q) if d.size else math.nan, n=d.size))
            rows.append(_row("delay_mean", d.mean() if d.size else math.nan, n=d.size))
            rows.append(_row("delay_max", d.max() if d.size else math.nan, n=d.size))
        for s in names:
            for kind in ("rmse", "peak"):
                pre = v[f"track_{s}_{kind}_pre"].to_numpy(float)
                post = v[f"track_{s}_{kind}_post"].to_numpy(float) if f"track_{s}_{kind}_post" in v else pre * np.nan
                whole = flight_tracking(v, s, kind, es, hz)  # fault-free twins split at an onset: pre + post
                val = np.where(faulty, post, whole)
                e, lo, hi = stats.bootstrap_ci(val, "mean", level, n_boot, seed)
                rows.append(_row(f"track_{s}_{kind}", e, lo, hi, n=np.isfinite(val).sum()))
                if faulty.any():
                    dev = (post - pre)[faulty]
                    e, lo, hi = stats.bootstrap_ci(dev, "mean", level, n_boot, seed)
                    rows.append(_row(f"track_{s}_{kind}_dev", e, lo, hi, n=np.isfinite(dev).sum()))
        out += [base | r for r in rows]
    cols = by + ["metric", "value", "lo", "hi", "count", "n"]
    return pd.DataFrame(out, columns=cols)


def confusion(decided: pd.DataFrame, by: Sequence[str] = ("fault_type", "magnitude"),
              n_sensors: int | None = None) -> pd.DataFrame:
    """Confusion counts: true faulty sensor × decided sensor (incl. none/unknown), per cell.

    Rows are valid (``status == "ok"``) realizations; fault-free ones have
    true sensor −1 and (no post-onset window) decision :data:`NONE`; their
    false alarms are counted by ``false_alarm_rate`` instead.

    Returns
    -------
    DataFrame
        Columns ``*by, true, decided, count`` with every combination of the
        true sensors present and the decided codes ``0..p-1, -1, -2``
        (zero counts included so the table is complete).
    """
    by = list(by)
    v = decided.loc[decided["status"] == "ok"]
    p = n_sensors if n_sensors is not None else int(max(v["fault_sensor"].max(), v["isolated"].max(), 0)) + 1
    codes = list(range(p)) + [NONE, UNKNOWN]
    out = []
    groups = v.groupby(by, sort=True, dropna=False) if by else [((), v)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        ct = pd.crosstab(g["fault_sensor"], g["isolated"])
        for t in sorted(g["fault_sensor"].unique()):
            for c in codes:
                cnt = int(ct.loc[t, c]) if (t in ct.index and c in ct.columns) else 0
                out.append(dict(zip(by, key)) | {"true": int(t), "decided": int(c), "count": cnt})
    return pd.DataFrame(out, columns=by + ["true", "decided", "count"])


def confusion_wide(conf: pd.DataFrame, labels: Sequence[str] | None = None) -> pd.DataFrame:
    """Pivot tidy confusion counts (summed over cells) into true × decided."""
    m = conf.groupby(["true", "decided"])["count"].sum().unstack(fill_value=0)
    order = [c for c in m.columns if c >= 0] + [c for c in (NONE, UNKNOWN) if c in m.columns]
    m = m[order]

    def lab(c):
        if c == NONE:
            return "none"
        if c == UNKNOWN:
            return "unknown"
        return labels[c] if labels is not None and c < len(labels) else str(c)

    m.columns = [lab(c) for c in m.columns]
    m.index = ["fault-free" if t < 0 else lab(t) for t in m.index]
    return m


def wide(metrics: pd.DataFrame, by: Sequence[str], names: Sequence[str] | None = None) -> pd.DataFrame:
    """One row per cell, columns ``metric``, ``metric_lo``, ``metric_hi`` (for CSV summaries)."""
    m = metrics if names is None else metrics[metrics["metric"].isin(names)]
    by = list(by)
    # set_index/unstack keeps only the cells present (pivot_table would form the full product)
    idx = m.set_index(by + ["metric"])
    val, lo, hi = (idx[c].unstack("metric") for c in ("value", "lo", "hi"))
    parts = [val]
    for name, t in (("lo", lo), ("hi", hi)):
        t = t[[c for c in t.columns if c in RATE_METRICS or c.startswith(("delay_median", "delay_p90", "track_"))]]
        t.columns = [f"{c}_{name}" for c in t.columns]
        parts.append(t)
    w = pd.concat(parts, axis=1)
    w = w[sorted(w.columns, key=lambda c: (c.rsplit("_", 1)[0] if c.endswith(("_lo", "_hi")) else c, c))]
    return w.reset_index()


def claims(
    metrics: pd.DataFrame,
    by: Sequence[str],
    detection_target: float = 0.95,
    far_target: float | None = None,
    level: float = 0.95,
    method: str = "wilson",
) -> pd.DataFrame:
    """Which cells support "detection rate ≥ target" / "false-alarm rate ≤ target".

    The false-alarm claim is checked on fault-free cells only (``fault_sensor < 0``
    when that column is present): the per-flight target refers to whole fault-free flights.

    Returns
    -------
    DataFrame
        ``*by, claim, verdict, estimate, lo, hi, n, n_needed``; a verdict
        ``"too few realizations"`` says the interval straddles the target
        and ``n_needed`` estimates the realizations that would settle it.
    """
    by = list(by)
    rows = []
    for metric, target, direction in (("detection_rate", detection_target, "at_least"),
                                      ("false_alarm_rate", far_target, "at_most")):
        if target is None:
            continue
        m = metrics[metrics["metric"] == metric]
        if metric == "false_alarm_rate" and "fault_sensor" in m.columns:
            # the per-flight target is a claim about fault-free flights; a faulty cell's false alarms cover
            # only its shorter pre-onset window [eval_start, onset)
            m = m[m["fault_sensor"] < 0]
        for _, r in m.iterrows():
            if not r["n"] > 0:
                continue
            c = stats.assess_claim(int(r["count"]), int(r["n"]), target, direction, level, method)
            rows.append({b: r[b] for b in by} | {
                "claim": f"{metric} {'>=' if direction == 'at_least' else '<='} {target:g}",
                "verdict": c.verdict, "estimate": c.estimate, "lo": c.lo, "hi": c.hi,
                "n": c.n, "n_needed": c.n_needed})
    return pd.DataFrame(rows, columns=by + ["claim", "verdict", "estimate", "lo", "hi", "n", "n_needed"])
