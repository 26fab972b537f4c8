"""The report of recorded flights through the monitor (``lpvjax replay``): alarms, the noise model's verdict, a
figure per log.

Files (one consistent set, :func:`lpvjax.io.output_set`): ``report.md``; ``innovations.csv`` (per log and sensor:
readings, std, fraction beyond 3σ, lag-1 autocorrelation, the lag used, the verdict, and the same with the fitted
GNSS lag); ``alarms.csv`` (per log and residual: the time its first alarm was known, from the replayed window's start); with injected faults ``injected.csv`` (per log and cell: valid, detected and isolated realizations,
:func:`lpvjax.replay.inject.detection_table`); ``figures/<log>.png``; ``manifest.json`` (the files' hashes, the design, thresholds, options, versions).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ...io import atomic_write_table, atomic_write_text, output_set, versions  # noqa: E402
from ...replay.diagnostics import BEYOND_MAX, LAG1_MAX, STD_FACTOR  # noqa: E402
from .common import md_table  # noqa: E402
from .plots import residual_label, save_figure  # noqa: E402
from .sim_to_real import agreement, agreement_lines  # noqa: E402

__all__ = ["innovation_table", "alarm_table", "plot_replay", "write_replay_report"]


def _stem(path: str, k: int) -> str:
    name = Path(path).stem if path else f"flight{k}"
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def innovation_table(replays: list[tuple[str, Any]]) -> pd.DataFrame:
    """Per log and sensor, the whitened innovations' statistics with the design's lag and with the fitted one."""
    rows = []
    for log, rp in replays:
        fitted = {s.sensor: s for s in rp.stats_fitted}
        for s in rp.stats:
            f = fitted.get(s.sensor)
            rows.append(
                {
                    "log": log,
                    "sensor": s.sensor,
                    "readings": s.readings,
                    "std": s.std,
                    "beyond3": s.beyond3,
                    "lag1": s.lag1,
                    "lag_s": s.lag,
                    "consistent": s.consistent,
                    "std_fitted_lag": np.nan if f is None else f.std,
                    "beyond3_fitted_lag": np.nan if f is None else f.beyond3,
                    "lag1_fitted_lag": np.nan if f is None else f.lag1,
                    "fitted_lag_s": np.nan if f is None else f.lag,
                }
            )
    return pd.DataFrame(rows)


def alarm_table(replays: list[tuple[str, Any]]) -> pd.DataFrame:
    """Per log and residual: seconds from the replayed window's start to the time its first alarm was known (inf:
    none; alarms count from ``settle`` seconds on, the figures' time axis)."""
    rows = []
    for log, rp in replays:
        t0 = rp.inputs.t[0]
        names = rp.inputs.sensors
        for i in range(len(names)):
            ta = np.inf if rp.first_alarm is None else float(rp.first_alarm[i])
            rows.append(
                {
                    "log": log,
                    "residual": residual_label(i, names),
                    "threshold": np.nan if rp.thresholds is None else float(rp.thresholds[i]),
                    "first_alarm_s": ta - t0 if math.isfinite(ta) else np.inf,
                    "evaluated_from_s": float(rp.settle),
                    "replayed_s": float(rp.inputs.t[-1] - t0),
                }
            )
    return pd.DataFrame(rows)


def plot_replay(rp: Any, title: str):
    """Three panels: the residuals over their thresholds with the alarms; each sensor's whitened innovations at
    its readings with ±3; the flight path (GNSS north-east)."""
    inp = rp.inputs
    t = inp.t - inp.t[0]
    names = inp.sensors
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), gridspec_kw={"width_ratios": [2.2, 2.2, 1.2]})
    thr = rp.thresholds
    stat = rp.stat if rp.stat is not None else rp.r
    for i in range(len(names)):
        y = stat[:, i] / (thr[i] if thr is not None else 1.0)
        ax[0].plot(t, y, lw=0.8, label=residual_label(i, names))
    if thr is not None:
        ax[0].axhline(1.0, color="k", lw=1, ls="--", label="threshold")
        if rp.first_alarm is not None:
            for i, ta in enumerate(rp.first_alarm):
                if math.isfinite(ta):
                    ax[0].axvline(ta - inp.t[0], color=f"C{i}", lw=1, ls=":")
    ax[0].axvspan(0, rp.settle, color="0.9", label="not evaluated (settling)")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("s from the replayed window's start")
    ax[0].set_ylabel(f"{rp.detector} statistic / threshold" if thr is not None else "residual norm")
    ax[0].legend(fontsize=7, loc="upper right", ncol=2)
    ax[0].set_title("residuals (dotted: first alarm, when known)", fontsize=9)
    for j, s in enumerate(names):
        sel = inp.fresh[:, j]
        ax[1].plot(t[sel], rp.e[sel, j], ".", ms=1.5, label=s)
    ax[1].axhline(3, color="k", lw=0.8, ls="--")
    ax[1].axhline(-3, color="k", lw=0.8, ls="--", label="±3 (white, unit variance: 0.27 % beyond)")
    ax[1].set_xlabel("s from the replayed window's start")
    ax[1].set_ylabel("whitened innovation at the readings")
    ax[1].legend(fontsize=7, loc="upper right", markerscale=4)
    ax[1].set_title("innovations in units of the design's noise model", fontsize=9)
    gx = [j for j, s in enumerate(names) if s == "x"]
    gy = [j for j, s in enumerate(names) if s == "y"]
    if gx and gy:
        sx, sy = inp.fresh[:, gx[0]], inp.fresh[:, gy[0]]
        ax[2].plot(inp.y[sy, gy[0]], inp.y[sx, gx[0]], "-", lw=0.8)
        ax[2].set_xlabel("east (m, from the first reading)")
        ax[2].set_ylabel("north (m)")
        ax[2].set_aspect("equal", adjustable="datalim")
        ax[2].set_title("GNSS path", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _verdict_text(rp: Any) -> str:
    bad = [f"{s.sensor}: {s.why()}" for s in rp.stats if not s.consistent]
    if not bad:
        return "consistent with the design's noise model"
    return "**not consistent** with the design's noise model (" + "; ".join(bad) + ")"


def pooled_detection(
    injected: list[dict], level: float = 0.95, n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per cell (sensor, type, magnitude) the injected realizations of every log pooled: detected and isolated
    counts, their rates and ``level`` intervals.

    The realizations of one log share its recorded noise (their detection windows overlap), so they are not
    independent: the interval resamples the logs (a cluster bootstrap of the pooled ratio, seed ``seed``), and
    only a cell of one log gets the Wilson interval of its realizations, which takes them as independent."""
    from ..stats.intervals import wilson_interval
    from ..stats.resampling import bootstrap_ci

    df = pd.DataFrame(injected)
    if not len(df):
        return df
    key = ["sensor", "fault_type", "magnitude"]
    g = df.groupby(key, sort=True)[["valid", "detected", "isolated"]].sum().reset_index()
    g["logs"] = df.groupby(key, sort=True).size().to_numpy()
    for what in ("detected", "isolated"):
        g[f"{what}_rate"] = g[what] / g["valid"].where(g["valid"] > 0)
        lo, hi = wilson_interval(g[what].to_numpy(), np.maximum(g["valid"].to_numpy(), 1), level)
        for i, (_, cell) in enumerate(df.groupby(key, sort=True)):
            k, n = cell[what].to_numpy(float), cell["valid"].to_numpy(float)
            if len(cell) < 2 or n.sum() <= 0:
                continue

            def ratio(a, axis=-1, k=k, n=n):  # the pooled rate of a resample of the logs
                idx = np.asarray(a, int)
                return k[idx].sum(axis=axis) / np.maximum(n[idx].sum(axis=axis), 1.0)

            _, lo[i], hi[i] = bootstrap_ci(np.arange(len(cell)), ratio, level, n_boot, seed)
        g[f"{what}_lo"], g[f"{what}_hi"] = lo, hi
    return g


def minimum_detectable(pooled: pd.DataFrame, target: float = 0.95) -> pd.DataFrame:
    """Per sensor and fault type: the smallest injected magnitude whose pooled detection rate is ``>= target``."""
    rows = []
    for (sensor, kind), g in pooled.groupby(["sensor", "fault_type"], sort=True):
        ok = g[g["detected_rate"] >= target].sort_values("magnitude")
        rows.append(
            {
                "sensor": sensor,
                "fault_type": kind,
                "mdf": float(ok["magnitude"].iloc[0]) if len(ok) else np.nan,
                "largest_injected": float(g["magnitude"].max()),
            }
        )
    return pd.DataFrame(rows)


def _injection_section(injected: list[dict], meta: dict[str, Any]) -> list[str]:
    pooled = pooled_detection(injected)
    if not len(pooled):
        return []
    L = ["## Faults injected into the recorded readings\n"]
    L.append(
        f"{meta.get('n')} realizations per log and cell, onsets uniform over each log's evaluated window less the "
        f"{meta.get('window'):g} s detection window (seed {meta.get('seed')}); a fault is detected when a residual "
        "that reads the faulty sensor alarms within that window, isolated when the alarms' signature is that "
        "sensor's incidence column. Realizations whose log had already alarmed before the onset are left out "
        "(`valid`). Pooled over the logs, with 95 % intervals that resample the logs (a log's realizations "
        "share its recorded noise, so they are not independent; a cell of one log: Wilson):\n"
    )
    show = pooled.copy()
    for what in ("detected", "isolated"):
        show[what] = [
            f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" if n else "–"
            for k, n, lo, hi in zip(show[what], show["valid"], show[f"{what}_lo"], show[f"{what}_hi"])
        ]
    L.append(md_table(show[["sensor", "fault_type", "magnitude", "logs", "detected", "isolated"]]) + "\n")
    mdf = minimum_detectable(pooled)
    L.append(
        "Smallest injected magnitude detected in ≥ 95 % of the pooled realizations (NaN: none on the grid):\n"
    )
    L.append(md_table(mdf) + "\n")
    return L


def write_replay_report(
    replays: list[tuple[str, Any]],
    out: str | Path,
    meta: dict[str, Any],
    figures: bool = True,
    injected: list[dict] | None = None,
    predicted: tuple[str, pd.DataFrame] | None = None,
) -> Path:
    """Write the replay's files (module docstring) into ``out``; returns the path of ``report.md``.
    ``predicted``: a sweep's folder and its cells (:func:`lpvjax.evaluate.report.sim_to_real.load_predicted`),
    compared with the real rates in the section "Simulated against real"."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    innov, alarms = innovation_table(replays), alarm_table(replays)
    with output_set(out, {**meta, "versions": versions()}) as stage:
        atomic_write_table(stage / "innovations.csv", innov)
        atomic_write_table(stage / "alarms.csv", alarms)
        if injected:
            atomic_write_table(stage / "injected.csv", pd.DataFrame(injected))
        L = ["# Recorded flights through the monitor\n"]
        L.append(
            f"Design `{meta.get('design', '')}` (hash `{str(meta.get('design_hash', ''))[:16]}`); thresholds "
            f"{meta.get('thresholds_text', 'none: residuals and statistics only')}. Each log is replayed over "
            f"its in-air window less {meta.get('margin', 0):g} s at each end; the first "
            f"{meta.get('settle', 0):g} s of it are not evaluated (the filters settling from their prior). "
            "Alarms are counted from then on, at the time their readings had arrived.\n"
        )
        flown = [rp for _, rp in replays]
        hours = sum(float(rp.inputs.t[-1] - rp.inputs.t[0] - rp.settle) for rp in flown) / 3600.0
        with_alarm = sum(rp.alarmed for rp in flown)
        if meta.get("thresholds_text") and hours > 0:
            L.append(
                f"**False alarms**: {with_alarm} of {len(flown)} flights raised an alarm: "
                f"{with_alarm / hours:.1f} per evaluated flight-hour ({hours * 60:.1f} min evaluated in all; a "
                "flight's first alarm counts, as a supervisor would act on it). The logs are taken as "
                "fault-free: every alarm counts as false.\n"
            )
        cons = sum(rp.consistent for rp in flown)
        L.append(
            f"**Noise model**: {cons} of {len(flown)} flights consistent with the design's noise model. A sensor "
            f"is consistent when its whitened innovations at its readings have a std within ×{STD_FACTOR:g} of "
            f"1, at most {100 * BEYOND_MAX:g} % of them beyond 3 (white Gaussian: 0.27 %) and a lag-1 "
            f"autocorrelation of at most {LAG1_MAX:g} in size (white: 0).\n"
        )
        L += _injection_section(injected or [], meta)
        if predicted is not None:
            pooled = pooled_detection(injected or [])
            table = agreement(pooled, predicted[1]) if len(pooled) else pd.DataFrame()
            if len(table):
                atomic_write_table(stage / "agreement.csv", table)
            L += agreement_lines(table, predicted[1], with_alarm, hours, predicted[0])
        L.append("## Per log\n")
        for k, (log, rp) in enumerate(replays):
            stem = _stem(log, k)
            L.append(f"### {Path(log).name or stem}\n")
            inp = rp.inputs
            L.append(
                f"Replayed {inp.t[-1] - inp.t[0]:.1f} s (log clock {inp.t[0]:.1f}–{inp.t[-1]:.1f} s) at "
                f"dt = {inp.dt:g} s; GNSS lag: the design's {float(np.max(inp.lag)):g} s"
                + (f", the best fit to this log {rp.fitted_lag:g} s" if math.isfinite(rp.fitted_lag) else "")
                + f". Verdict: {_verdict_text(rp)}.\n"
            )
            if rp.first_alarm is not None:
                hits = [
                    f"{residual_label(i, inp.sensors)} at {ta - inp.t[0]:.1f} s"
                    for i, ta in enumerate(rp.first_alarm)
                    if math.isfinite(ta)
                ]
                L.append(
                    f"Alarms (s from the replayed window's start, as in the figure; evaluated from {rp.settle:g} s): "
                    + (", ".join(hits) if hits else "none")
                    + ".\n"
                )
            rows = innov[innov["log"] == log].drop(columns=["log"])
            L.append(md_table(rows) + "\n")
            if figures:
                fig = plot_replay(rp, Path(log).name or stem)
                save_figure(fig, stage / "figures" / stem, formats=["png"])
                L.append(
                    f"![{stem}: residuals over thresholds, whitened innovations, GNSS path](figures/{stem}.png)\n"
                )
        atomic_write_text(stage / "report.md", "\n".join(L))
    return out / "report.md"
