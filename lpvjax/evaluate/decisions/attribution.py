"""Attribution of a sweep's loop variants: which mechanism of the closed loop makes isolation poor?

A sweep with a ``variant`` grid axis (``[variants]`` tables of scenario keys, e.g. ``sweeps/attribution.toml``)
flies the same faults, seeds and decision rules in several loops that differ from the first (reference)
variant by one mechanism.  This module summarizes each variant -- its fault-free residual floor, its false
alarms, divergence, detection and isolation -- and ranks the one-change variants by how much isolation they
lose or gain against the reference, so that a report can say which mechanism dominates, with intervals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import pandas as pd

from .. import stats

__all__ = ["variant_summary", "attribution_text"]


def variant_summary(decided: pd.DataFrame, sensors: Sequence[str], level: float = 0.95) -> pd.DataFrame:
    """One row per variant (in first-seen order): fault-free floor and rates pooled over its faulty cells.

    Columns: ``variant``, ``floor_<sensor>`` (median fault-free persistent peak of the residual without that
    sensor, sensor units), ``false_alarm_rate``, ``diverged``, ``detection_rate``, ``isolation`` with
    ``isolation_lo``/``isolation_hi`` (correctly isolated / evaluable faulty flights over every faulty cell,
    Wilson), ``isolation_of_detected`` and ``isolation_<magnitude>`` per fault magnitude.
    """
    rows = []
    for variant in pd.unique(decided["variant"]):
        v = decided[decided["variant"] == variant]
        ok = v["status"] == "ok"
        free = v[(v["fault_sensor"] < 0) & ok]
        faulty = v[v["fault_sensor"] >= 0]
        fo = faulty[faulty["status"] == "ok"]
        row = {"variant": variant}
        for k, s in enumerate(sensors):
            col = f"r{k}_ppeak_pre"
            row[f"floor_{s}"] = float(np.nanmedian(free[col])) if len(free) and col in free else np.nan
        row["false_alarm_rate"] = float(free["false_alarm"].mean()) if len(free) else np.nan
        row["diverged"] = float((faulty["status"] != "ok").mean()) if len(faulty) else np.nan
        row["detection_rate"] = float(fo["detected"].mean()) if len(fo) else np.nan
        # correct isolations over every evaluable faulty flight: a loop that detects less cannot look better
        correct = (fo["detected"] & (fo["isolated"] == fo["fault_sensor"])).to_numpy(bool)
        est, lo, hi = stats.proportion_interval(int(correct.sum()), len(fo), level)
        det = fo["detected"].to_numpy(bool)
        row.update(
            {
                "isolation": float(est),
                "isolation_lo": float(lo),
                "isolation_hi": float(hi),
                "n_faulty": len(fo),
                "isolation_of_detected": float(correct.sum() / det.sum()) if det.any() else np.nan,
            }
        )
        for m, g in fo.groupby(fo["magnitude"]):
            row[f"isolation_{m:g}"] = float((g["detected"] & (g["isolated"] == g["fault_sensor"])).mean())
        rows.append(row)
    return pd.DataFrame(rows)


def attribution_text(summary: pd.DataFrame, descriptions: dict[str, str] | None = None) -> str:
    """Markdown: which variant (one mechanism changed against the first, reference, variant) changes
    isolation most, with the pooled accuracies and their intervals."""
    if len(summary) < 2:
        return ""
    descriptions = descriptions or {}
    ref = summary.iloc[0]
    others = summary.iloc[1:].copy()
    others["delta"] = others["isolation"] - ref["isolation"]
    # idxmin/idxmax give a row label (the stub: Hashable) and .loc of it a row (the stub: row or frame);
    # the summary's rows carry unique int labels
    worst = cast(pd.Series, others.loc[cast(int, others["delta"].idxmin())])
    best = cast(pd.Series, others.loc[cast(int, others["delta"].idxmax())])

    def fmt(r) -> str:
        return (
            f"`{r['variant']}` ({descriptions.get(r['variant'], 'variant')}): isolation "
            f"{100 * r['isolation']:.1f} % [{100 * r['isolation_lo']:.1f}, {100 * r['isolation_hi']:.1f}]"
        )

    lines = [
        f"Reference loop `{ref['variant']}`: isolation {100 * ref['isolation']:.1f} % "
        f"[{100 * ref['isolation_lo']:.1f}, {100 * ref['isolation_hi']:.1f}] of {int(ref['n_faulty'])} "
        "evaluable faulty flights (correctly isolated / flights)."
    ]
    if worst["delta"] < 0:
        lines.append(
            f"The mechanism that costs most: {fmt(worst)}, {100 * worst['delta']:+.1f} points against the "
            "reference."
        )
    if best["delta"] > 0:
        lines.append(
            f"The largest gain: {fmt(best)}, {100 * best['delta']:+.1f} points (an idealized variant bounds "
            "what the remaining mechanisms cost)."
        )
    return " ".join(lines)
