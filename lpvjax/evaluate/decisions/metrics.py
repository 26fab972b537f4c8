"""Per-scenario-cell metrics as tidy pandas tables, every rate with its interval.

Input is a *decided* table (:func:`lpvjax.evaluate.decisions.isolation.decide`): one row per
realization with ``fault_sensor``, ``fault_type``, ``magnitude``, ``onset``,
``status``, ``false_alarm``, ``detected``, ``detection_delay``, ``isolated``
and the ``track_*`` columns.  A *cell* is one combination of the ``by``
columns (default: fault sensor, fault type, magnitude, plus any sweep
columns the caller adds).

Output of :func:`cell_metrics` is long ("tidy"): one row per cell × metric
with ``value``, ``lo``, ``hi`` (interval bounds; NaN where a metric has
none), ``count`` (numerator, for rates) and ``n`` (denominator / sample size).
Realizations whose ``status`` is not ``"ok"`` (diverged, non-finite) are
excluded from every other rate and reported as ``n_diverged`` / ``n_nonfinite`` and as the
``diverged_rate`` (diverged / all flights of the cell, with its interval).  Loss of control as a user means it
is wider: ``lost_control_rate`` counts the diverged flights and the valid ones whose true position ended up more
than :data:`LOSS_OF_CONTROL` metres from the reference at some sample (a tracking error, e.g. a vehicle that
sinks for want of thrust); such a flight still counts in every other rate.  Faulty flights
with a false alarm before onset (``pre_alarmed``) are counted as ``n_pre_alarmed`` and excluded from the
detection, delay and isolation statistics (``lpvjax.evaluate.decisions.isolation``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat, cast

import numpy as np
import pandas as pd

from ...errors import ConfigError
from .. import stats
from .isolation import NONE, ORACLE_METRIC, PRE_ALARMED, UNKNOWN, decision_label

__all__ = [
    "DEFAULT_BY",
    "cell_metrics",
    "confusion",
    "confusion_wide",
    "wide",
    "claims",
    "claim_min_n",
    "flight_hours",
    "flight_tracking",
    "lost_control",
    "LOSS_OF_CONTROL",
    "POSITION_OUTPUTS",
]

#: Loss of control (m): a flight whose true position is this far from the reference in any tracked position
#: output at some sample of the evaluated flight: far beyond the fault-free tracking errors (centimetres) and
#: the largest sensor biases the shipped grids fly (2 m).  A vehicle that sinks for want of thrust gets there in
#: seconds; so would one that follows a drifting sensor for long enough -- off its set point either way.
LOSS_OF_CONTROL = 10.0
#: The tracked outputs that are positions (m), whose errors :func:`lost_control` reads.
POSITION_OUTPUTS = ("x", "y", "z")

DEFAULT_BY = ("fault_sensor", "fault_type", "magnitude")
RATE_METRICS = (
    "detection_rate",
    "missed_detection_rate",
    "false_alarm_rate",
    "isolation_accuracy",
    "correct_isolation_rate",
    "unknown_rate",
    "misisolation_rate",
    "diverged_rate",
    "lost_control_rate",
    "pre_alarm_rate",
    "other_alarm_rate",
    "false_alarm_flights_per_hour",
    ORACLE_METRIC,
)


def claim_min_n(target: float, level: float = 0.95, method: str = "wilson") -> int:
    """Fewest flights a cell needs before "detection rate ≥ ``target``" can be supported at all (every
    flight detected: the one-sided lower bound reaches the target), e.g. 52 for 0.95 (Wilson, 95 %).
    Cells with fewer evaluable flights are not reported as rates."""
    return stats.n_for_zero_events(1.0 - float(target), level, method)


def _flags(df: pd.DataFrame, name: str) -> np.ndarray:
    return df[name].to_numpy(bool) if name in df.columns else np.zeros(len(df), bool)


def flight_hours(table: pd.DataFrame, eval_start: float, horizon: float) -> np.ndarray:
    """Hours of evaluated flight exposed to false alarms per realization: ``[eval_start, onset)`` for
    faulty realizations, the whole ``[eval_start, T]`` for fault-free ones (whatever their onset)."""
    onset = table["onset"].to_numpy(float)
    faulty = table["fault_sensor"].to_numpy() >= 0 if "fault_sensor" in table.columns else np.isfinite(onset)
    end = np.minimum(np.where(np.isfinite(onset) & faulty, onset, horizon), horizon)
    return np.maximum(end - eval_start, 0.0) / 3600.0


def flight_tracking(
    table: pd.DataFrame,
    output: str,
    kind: str = "rmse",
    eval_start: float | None = None,
    horizon: float | None = None,
) -> np.ndarray:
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
    es = (
        np.full(len(table), float(eval_start))
        if eval_start is not None
        else (table["eval_start"].to_numpy(float) if "eval_start" in table.columns else None)
    )
    hz = (
        np.full(len(table), float(horizon))
        if horizon is not None
        else (table["horizon"].to_numpy(float) if "horizon" in table.columns else None)
    )
    if es is None or hz is None:
        return pre
    on = table["split"].to_numpy(float)
    with np.errstate(invalid="ignore"):
        w_pre, w_post = np.clip(on - es, 0, None), np.clip(hz - on, 0, None)
        ms = (w_pre * np.nan_to_num(pre) ** 2 + w_post * post**2) / (w_pre + w_post)
    return np.where(split & (w_pre + w_post > 0), np.sqrt(ms), pre)


def _row(
    metric: str,
    value: SupportsFloat,
    lo: SupportsFloat = math.nan,
    hi: SupportsFloat = math.nan,
    count: SupportsFloat = math.nan,
    n: SupportsFloat = math.nan,
) -> dict[str, Any]:
    return {
        "metric": metric,
        "value": float(value),
        "lo": float(lo),
        "hi": float(hi),
        "count": float(count),
        "n": float(n),
    }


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
        Output of :func:`lpvjax.evaluate.decisions.isolation.decide` (possibly concatenated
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
        ``n_total``, ``n_valid``, ``n_diverged``, ``n_nonfinite``, ``n_pre_alarmed``; rates
        ``diverged_rate`` (diverged / all flights), ``lost_control_rate`` (:func:`lost_control` / all
        flights: the diverged ones and those that came far from the reference), ``false_alarm_rate`` (per valid
        flight), ``false_alarm_flights_per_hour`` (flights with a false alarm per hour of evaluated
        flight exposed to false alarms -- the simulator records first alarm times, not alarm counts, so
        this counts flights, not alarm events; Garwood interval); faulty cells: ``pre_alarm_rate``
        (pre-alarmed / valid), ``detection_rate`` and ``missed_detection_rate`` (over the evaluable
        flights: valid and not pre-alarmed), ``other_alarm_rate`` (alarms only on residuals outside the
        fault's incidence column / evaluable), ``isolation_accuracy`` (correct / detected),
        ``correct_isolation_rate`` (correct / evaluable), ``unknown_rate`` and ``misisolation_rate``
        (another sensor decided; / detected -- correct, unknown and mis-isolated add up to the
        detected flights) of the primary decision (``isolated``: causal, the directional rule anchored at the
        first alarm), ``isolation_accuracy_<rule>`` of each other ``isolated_<rule>`` column over the same
        detected flights -- ``isolation_accuracy_directional_oracle`` (:data:`ORACLE_METRIC`) is the
        directional rule anchored at the true onset, a reference that reads the onset (not a decision a monitor can take, and not an upper bound); delays of the detected flights ``delay_median`` and
        ``delay_p90`` (bootstrap intervals), ``delay_mean``, ``delay_p10``,
        ``delay_p25``, ``delay_p75``, ``delay_max``; tracking per output
        ``s``: ``track_{s}_rmse`` and ``track_{s}_peak`` (mean over
        realizations, bootstrap interval; post-onset window for faulty
        cells, the whole evaluated flight for fault-free ones) and for
        faulty cells ``track_{s}_rmse_dev`` / ``track_{s}_peak_dev`` (mean
        within-realization change post − pre onset: the deviation the
        fault causes); ``tilt_peak`` (rad, mean of the largest tilt after
        onset, whole flight for fault-free cells) when the table has it;
        ``online_correct_rate`` (the on-line supervisor isolated the faulty
        sensor, over evaluable faulty flights) when the loop reconfigures.
    """
    by = [b for b in by]
    decided = _checked_decided(decided, by)
    out = []
    groups = decided.groupby(by, sort=True, dropna=False) if by else [((), decided)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        base = dict(zip(by, key))
        rows = _count_rows(g, level, method)
        nlost = int(lost_control(g, tracked).sum()) if tracked else int((g["status"] == "diverged").sum())
        rows.append(_rate("lost_control_rate", nlost, len(g), level, method))
        v = g.loc[g["status"].to_numpy() == "ok"]
        faulty = v["fault_sensor"].to_numpy() >= 0
        es, hz, fa_rows = _false_alarm_rows(v, eval_start, horizon, level, method)
        rows += fa_rows
        if bool((g["fault_sensor"].to_numpy() >= 0).any()):  # rates reported (n = 0) even if all diverged
            # the other rules this cell's detector decides by (a baseline's columns are NaN: no rate, not 0)
            rules = [c for c in g.columns if c.startswith("isolated_") and not g[c].isna().all()]
            rows += _faulty_rows(
                v.loc[faulty].drop(
                    columns=[c for c in g.columns if c.startswith("isolated_") and c not in rules]
                ),
                level,
                method,
                n_boot,
                seed,
            )
        rows += _tracking_rows(v, faulty, list(tracked), es, hz, level, n_boot, seed)
        rows += _tilt_rows(v, faulty, level, n_boot, seed)
        out += [base | r for r in rows]
    cols = by + ["metric", "value", "lo", "hi", "count", "n"]
    return pd.DataFrame(out, columns=cols)


def lost_control(table: pd.DataFrame, tracked: Sequence[str] = POSITION_OUTPUTS) -> np.ndarray:
    """Per flight: diverged, or a valid flight whose peak true-position tracking error (pre and post window)
    in a tracked position output exceeds :data:`LOSS_OF_CONTROL` m (``False`` where the table has no such
    tracking column)."""
    status = table["status"].to_numpy()
    lost = status == "diverged"
    for s in (o for o in tracked if o in POSITION_OUTPUTS):
        for w in ("pre", "post"):
            c = f"track_{s}_peak_{w}"
            if c in table.columns:
                with np.errstate(invalid="ignore"):
                    lost |= (status == "ok") & (table[c].to_numpy(float) > LOSS_OF_CONTROL)
    return lost


def _checked_decided(decided: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """The decided table, checked to hold the columns the metrics need."""
    missing = [
        b for b in by + ["fault_sensor", "status", "false_alarm", "detected"] if b not in decided.columns
    ]
    if missing:
        raise ConfigError(f"decided table: missing column(s) {', '.join(missing)}")
    return decided


def _count_rows(g: pd.DataFrame, level: float, method: str) -> list[dict]:
    """A cell's flight counts by status and its diverged rate, over all its flights."""
    status = g["status"].to_numpy()
    ok = status == "ok"
    ndiv = int(np.sum(status == "diverged"))
    return [
        _row("n_total", len(g), n=len(g)),
        _row("n_valid", ok.sum(), n=len(g)),
        _row("n_diverged", ndiv, n=len(g)),
        _row("n_nonfinite", np.sum(status == "nonfinite"), n=len(g)),
        _rate("diverged_rate", ndiv, len(g), level, method),
    ]


def _false_alarm_rows(
    v: pd.DataFrame, eval_start: float | None, horizon: float | None, level: float, method: str
) -> tuple[Any, Any, list[dict]]:
    """The false-alarm rate per valid flight and per hour: ``(eval_start, horizon, rows)``, the window found
    from the arguments or the table's columns (``None`` when neither has it)."""
    n = len(v)
    fa = int(v["false_alarm"].sum())
    rows = [_rate("false_alarm_rate", fa, n, level, method)]
    es = (
        eval_start
        if eval_start is not None
        else (v["eval_start"].iloc[0] if "eval_start" in v and n else None)
    )
    hz = horizon if horizon is not None else (v["horizon"].iloc[0] if "horizon" in v and n else None)
    if es is not None and hz is not None and n:
        hours = float(flight_hours(v, float(es), float(hz)).sum())
        if hours > 0:
            r, lo, hi = stats.poisson_rate_interval(fa, hours, level)
            rows.append(_row("false_alarm_flights_per_hour", r, lo, hi, fa, hours))
    return es, hz, rows


def _faulty_rows(vf: pd.DataFrame, level: float, method: str, n_boot: int, seed: int) -> list[dict]:
    """A faulty cell's rates over its valid faulty flights ``vf``: pre-alarms, then over the evaluable ones
    (not pre-alarmed) detection, isolation, delays and the on-line supervisor's decision."""
    pre = _flags(vf, "pre_alarmed")
    kp = int(pre.sum())
    rows = [_row("n_pre_alarmed", kp, n=len(vf)), _rate("pre_alarm_rate", kp, len(vf), level, method)]
    vf = vf.loc[~pre]  # evaluable: valid, and nothing in alarm before onset
    nf = len(vf)
    det = vf["detected"].to_numpy(bool)
    kd = int(det.sum())
    rows.append(_rate("detection_rate", kd, nf, level, method))
    rows.append(_rate("missed_detection_rate", nf - kd, nf, level, method))
    rows.append(_rate("other_alarm_rate", int((_flags(vf, "other_alarm") & ~det).sum()), nf, level, method))
    rows += _isolation_rows(vf, det, level, method)
    rows += _delay_rows(vf, level, n_boot, seed)
    if "online_isolated" in vf.columns and nf and vf["online_isolated"].notna().all():
        # the on-line supervisor's own decision (a loop that reconfigures)
        truth = vf["fault_sensor"].to_numpy(int)
        on_iso = vf["online_isolated"].to_numpy(float)
        rows.append(_rate("online_correct_rate", int(np.sum(on_iso == truth)), nf, level, method))
    return rows


def _isolation_rows(vf: pd.DataFrame, det: np.ndarray, level: float, method: str) -> list[dict]:
    """Correct, unknown and mis-isolated shares of the detected flights ``det`` of the evaluable flights ``vf``,
    for the sweep's first rule and the accuracy of each other rule (``isolated_<rule>`` columns)."""
    nf, kd = len(vf), int(det.sum())
    truth = vf["fault_sensor"].to_numpy(int)
    iso = vf["isolated"].to_numpy(int)
    correct = int(np.sum(det & (iso == truth)))
    unknown = int(np.sum(det & (iso == UNKNOWN)))
    wrong = int(np.sum(det & (iso >= 0) & (iso != truth)))
    rows = [
        _rate("isolation_accuracy", correct, kd, level, method),
        _rate("correct_isolation_rate", correct, nf, level, method),
        _rate("unknown_rate", unknown, kd, level, method),
        _rate("misisolation_rate", wrong, kd, level, method),
    ]
    # the same flights decided by the other isolation rules of the sweep (lpvjax.evaluate.decisions.rules)
    for col in [c for c in vf.columns if c.startswith("isolated_")]:
        ok_r = det & (vf[col].to_numpy(float) == truth)
        rows.append(
            _rate(f"isolation_accuracy_{col[len('isolated_') :]}", int(ok_r.sum()), kd, level, method)
        )
    return rows


def _delay_rows(vf: pd.DataFrame, level: float, n_boot: int, seed: int) -> list[dict]:
    """Detection delays of the detected flights of ``vf``: median and p90 with bootstrap intervals, quantiles."""
    d = vf["detection_delay"].to_numpy(float)
    d = d[np.isfinite(d)]
    rows = []
    for name, st in (("delay_median", "median"), ("delay_p90", "p90")):
        e, lo, hi = stats.bootstrap_ci(d, st, level, n_boot, seed)
        rows.append(_row(name, e, lo, hi, n=d.size))
    for name, q in (("delay_p10", 0.1), ("delay_p25", 0.25), ("delay_p75", 0.75)):
        rows.append(_row(name, np.quantile(d, q) if d.size else math.nan, n=d.size))
    rows.append(_row("delay_mean", d.mean() if d.size else math.nan, n=d.size))
    rows.append(_row("delay_max", d.max() if d.size else math.nan, n=d.size))
    return rows


def _tracking_rows(
    v: pd.DataFrame,
    faulty: np.ndarray,
    names: list[str],
    es: Any,
    hz: Any,
    level: float,
    n_boot: int,
    seed: int,
) -> list[dict]:
    """Tracking errors per output: post-onset for faulty flights, whole flight for fault-free ones, and the
    deviation the fault causes (post - pre)."""
    rows = []
    for s in names:
        for kind in ("rmse", "peak"):
            pre = v[f"track_{s}_{kind}_pre"].to_numpy(float)
            post = (
                v[f"track_{s}_{kind}_post"].to_numpy(float) if f"track_{s}_{kind}_post" in v else pre * np.nan
            )
            whole = flight_tracking(v, s, kind, es, hz)  # fault-free twins split at an onset: pre + post
            val = np.where(faulty, post, whole)
            e, lo, hi = stats.bootstrap_ci(val, "mean", level, n_boot, seed)
            rows.append(_row(f"track_{s}_{kind}", e, lo, hi, n=np.isfinite(val).sum()))
            if faulty.any():
                dev = (post - pre)[faulty]
                e, lo, hi = stats.bootstrap_ci(dev, "mean", level, n_boot, seed)
                rows.append(_row(f"track_{s}_{kind}_dev", e, lo, hi, n=np.isfinite(dev).sum()))
    return rows


def _tilt_rows(v: pd.DataFrame, faulty: np.ndarray, level: float, n_boot: int, seed: int) -> list[dict]:
    """The excursion: mean largest tilt after onset (whole flight if fault-free), when the table has it."""
    if "tilt_peak_post" not in v.columns:
        return []
    tp = v["tilt_peak_post"].to_numpy(float)
    tw = np.fmax(v["tilt_peak_pre"].to_numpy(float), tp)
    val = np.where(faulty, tp, tw)
    e, lo, hi = stats.bootstrap_ci(val, "mean", level, n_boot, seed)
    return [_row("tilt_peak", e, lo, hi, n=np.isfinite(val).sum())]


#: Confusion-matrix column of flights that diverged or became non-finite (no decision).
LOST = -4


def confusion(
    decided: pd.DataFrame, by: Sequence[str] = ("fault_type", "magnitude"), n_sensors: int | None = None
) -> pd.DataFrame:
    """Confusion counts: true faulty sensor × decision, per cell, over *all* flights.

    Decisions: the sensors ``0..p-1``, :data:`~lpvjax.evaluate.decisions.isolation.NONE`,
    :data:`~lpvjax.evaluate.decisions.isolation.UNKNOWN`, :data:`~lpvjax.evaluate.decisions.isolation.PRE_ALARMED`
    and :data:`LOST` (the flight diverged or became non-finite: no decision).  Fault-free flights
    have true sensor −1 and (no post-onset decision) :data:`NONE`; their false alarms are counted by
    ``false_alarm_rate`` instead.  A flight that was not detected decided nothing (:data:`NONE`), whatever
    its isolation rule would have read, so a row's sensor columns add up to the detected flights of the
    isolation table.

    Returns
    -------
    DataFrame
        Columns ``*by, true, decided, count`` with every combination of the
        true sensors present and the decision codes (zero counts included so the table is complete).
    """
    by = list(by)
    iso = decided["isolated"].to_numpy(int)
    if (
        "detected" in decided.columns
    ):  # an undetected flight decided nothing, whatever its isolation rule read
        iso = np.where(decided["detected"].to_numpy(bool) | (iso == PRE_ALARMED), iso, NONE)
    v = decided.assign(isolated=np.where(decided["status"].to_numpy() == "ok", iso, LOST))
    p = n_sensors if n_sensors is not None else int(max(v["fault_sensor"].max(), v["isolated"].max(), 0)) + 1
    codes = list(range(p)) + [NONE, UNKNOWN, PRE_ALARMED, LOST]
    out = []
    groups = v.groupby(by, sort=True, dropna=False) if by else [((), v)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        ct = pd.crosstab(g["fault_sensor"], g["isolated"])
        for t in sorted(g["fault_sensor"].unique()):
            for c in codes:
                # a crosstab cell is a count; the stub types a cell as any scalar
                cnt = int(cast(int, ct.loc[t, c])) if (t in ct.index and c in ct.columns) else 0
                out.append(dict(zip(by, key)) | {"true": int(t), "decided": int(c), "count": cnt})
    return pd.DataFrame(out, columns=by + ["true", "decided", "count"])


def confusion_wide(conf: pd.DataFrame, labels: Sequence[str] | None = None) -> pd.DataFrame:
    """Pivot tidy confusion counts (summed over cells) into true × decided (sensors, then none, unknown,
    pre-alarmed, diverged)."""
    m = conf.groupby(["true", "decided"])["count"].sum().unstack(fill_value=0)
    decided = cast("pd.Index[int]", m.columns)  # the decision codes; unstack's stub types them as str
    order = [c for c in decided if c >= 0] + [c for c in (NONE, UNKNOWN, PRE_ALARMED, LOST) if c in m.columns]
    m = m[order]

    def lab(c):
        return "diverged" if c == LOST else decision_label(c, labels)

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
        t = t[
            [
                c
                for c in t.columns
                if c in RATE_METRICS or c.startswith(("delay_median", "delay_p90", "track_"))
            ]
        ]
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
    min_n: int | None = None,
) -> pd.DataFrame:
    """One row per cell: does it support "detection rate ≥ target" (faulty cells) or
    "false-alarm rate ≤ target" (fault-free cells)?

    The false-alarm claim is checked on fault-free cells only (``fault_sensor < 0``
    when that column is present): the per-flight target refers to whole fault-free flights.

    Returns
    -------
    DataFrame
        ``*by, claim, verdict, estimate, lo, hi, n, n_needed, n_total, n_diverged``.  Every cell of
        ``metrics`` appears once, so the verdicts add up to the cells: ``"supported"``, ``"refuted"``,
        ``"too few realizations"`` (the interval straddles the target; ``n_needed`` estimates the
        realizations that would settle it), ``"too few valid flights"`` (a faulty cell with fewer
        evaluable flights than ``min_n`` -- default :func:`claim_min_n`, the fewest with which the claim
        could be supported -- because flights diverged, became non-finite or were pre-alarmed: not
        assessed) and ``"no claim"`` (a fault-free cell with fixed thresholds: no target).
    """
    by = list(by)
    rows = []
    need = claim_min_n(detection_target, level, method) if min_n is None else int(min_n)
    cells = metrics[metrics["metric"] == "n_total"]
    get = {}
    for name in ("detection_rate", "false_alarm_rate", "n_diverged"):
        m = metrics[metrics["metric"] == name]
        get[name] = {tuple(_key(r[b]) for b in by): r for _, r in m.iterrows()}
    for _, c in cells.iterrows():
        k = tuple(_key(c[b]) for b in by)
        faulty = bool(c["fault_sensor"] >= 0) if "fault_sensor" in c.index else k in get["detection_rate"]
        base = {b: c[b] for b in by} | {
            "n_total": int(c["value"]),
            "n_diverged": int(get["n_diverged"][k]["value"]) if k in get["n_diverged"] else 0,
        }
        if faulty:
            claim, target, direction, r = (
                f"detection_rate >= {detection_target:g}",
                detection_target,
                "at_least",
                get["detection_rate"].get(k),
            )
        else:
            claim, target, direction, r = (
                (f"false_alarm_rate <= {far_target:g}" if far_target is not None else "false_alarm_rate"),
                far_target,
                "at_most",
                get["false_alarm_rate"].get(k),
            )
        nn = int(r["n"]) if r is not None and r["n"] == r["n"] else 0
        if target is None:
            rows.append(
                base
                | {
                    "claim": claim,
                    "verdict": "no claim",
                    "estimate": r["value"] if r is not None else math.nan,
                    "lo": math.nan,
                    "hi": math.nan,
                    "n": nn,
                    "n_needed": 0,
                }
            )
            continue
        if faulty and nn < need:
            rows.append(
                base
                | {
                    "claim": claim,
                    "verdict": "too few valid flights",
                    "estimate": math.nan,
                    "lo": math.nan,
                    "hi": math.nan,
                    "n": nn,
                    "n_needed": need,
                }
            )
            continue
        if r is None or nn == 0:  # no rate row for the cell counts as no valid flight
            rows.append(
                base
                | {
                    "claim": claim,
                    "verdict": "too few valid flights",
                    "estimate": math.nan,
                    "lo": math.nan,
                    "hi": math.nan,
                    "n": 0,
                    "n_needed": -1,
                }
            )
            continue
        a = stats.assess_claim(int(r["count"]), nn, target, direction, level, method)
        rows.append(
            base
            | {
                "claim": claim,
                "verdict": a.verdict,
                "estimate": a.estimate,
                "lo": a.lo,
                "hi": a.hi,
                "n": a.n,
                "n_needed": a.n_needed,
            }
        )
    return pd.DataFrame(
        rows,
        columns=by + ["claim", "verdict", "estimate", "lo", "hi", "n", "n_needed", "n_total", "n_diverged"],
    )


def _key(x):
    return "nan" if isinstance(x, float) and math.isnan(x) else x
