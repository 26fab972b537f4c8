"""Fault tolerance of a sweep's loop variants: what the on-line supervisor does to tracking, tilt and divergence.

A sweep whose variants set ``reconfigure`` (``sweeps/reconfiguration.toml``; the supervisor is
:mod:`lpvjax.sim.blocks.supervisor`) flies the same faults and seeds with and without it, so every faulty flight has
a twin in the reference variant (same realization index, same disturbance and fault draws).  Per faulty cell
and variant this module reports the post-onset RMS tracking error of the faulty sensor's channel, the largest
tilt after onset (the fault's *kick*), divergence, and the on-line supervisor's correct isolations; and, against
the reference variant, the paired difference of the tracking error (median of per-flight differences, bootstrap
interval, sign-flip p-value, :func:`lpvjax.evaluate.stats.paired_bootstrap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import pandas as pd

from ...choices import Detector, FaultType, Reconfigure
from ...sim.faults import target_name
from .. import stats

__all__ = ["tolerance_table", "tolerance_summary", "reconfiguring"]


def reconfiguring(variants: dict, names: Sequence[str]) -> dict[str, str]:
    """``variant -> reconfigure`` mode of each variant of ``names`` (``"off"`` unless its table sets it)."""
    return {v: str((variants.get(v) or {}).get("reconfigure", Reconfigure.OFF)) for v in names}


#: The tracking error of a cell faulting the IMU (which no tracked output is): the position error's RMS over the
#: tracked x, y, z, ``sqrt(sum of their post-onset RMS^2)`` (an IMU fault can move any of them).
IMU_TRACKING = "position"


def _channel(tracked: Sequence[str], sensors: Sequence[str], k: int) -> str | None:
    if k >= len(sensors):
        return IMU_TRACKING if any(s in tracked for s in ("x", "y", "z")) else None
    s = sensors[k]
    return s if s in tracked else None


def tolerance_table(
    decided: pd.DataFrame,
    sensors: Sequence[str],
    tracked: Sequence[str],
    level: float = 0.95,
    seed: int = 0,
    n_boot: int = 2000,
) -> pd.DataFrame:
    """One row per faulty cell (fault type, sensor, magnitude) and variant, over the GOS's flights (the supervisor
    isolates with it; a baseline detector's rows fly the same loop again).

    Columns: ``variant``, ``fault_type``, ``sensor``, ``magnitude``, ``n`` (flights), ``diverged`` (share of the cell's
    flights), ``online_correct`` (share of valid flights the supervisor isolated correctly; NaN without a
    supervisor), ``rmse`` (mean post-onset RMS tracking error of the faulty channel, valid flights; of the
    position, :data:`IMU_TRACKING`, for a fault of the IMU),
    ``tilt`` (mean largest tilt after onset, rad), and against the first variant ``d_rmse`` with
    ``d_lo``/``d_hi`` and ``p`` (median paired difference of ``rmse``, flights valid in both).
    """
    d = decided[decided["fault_sensor"] >= 0]
    if "detector" in d:
        d = d[d["detector"] == Detector.GOS]
    if "fault_type" not in d:
        d = d.assign(fault_type=FaultType.BIAS.value)
    position = [f"track_{s}_rmse_post" for s in ("x", "y", "z") if s in tracked]
    if position and all(c in d for c in position):
        d = d.assign(**{f"track_{IMU_TRACKING}_rmse_post": np.sqrt((d[position] ** 2).sum(axis=1))})
    variants = list(pd.unique(decided["variant"]))
    ref = variants[0]
    rows = []
    for key, g in d.groupby(["fault_type", "fault_sensor", "magnitude"], sort=True):
        ft, k, m = cast("tuple[str, int, float]", key)  # the stub types group keys as Hashable
        ch = _channel(tracked, sensors, int(k))
        col = f"track_{ch}_rmse_post" if ch else None
        base = g[g["variant"] == ref].set_index("realization")
        for v in variants:
            gv = g[g["variant"] == v]
            ok = gv["status"] == "ok"
            row = {
                "variant": v,
                "fault_type": ft,
                "sensor": target_name(int(k), sensors),
                "magnitude": m,
                "n": len(gv),
                "diverged": float((~ok).mean()) if len(gv) else np.nan,
            }
            vo = gv[ok]
            row["online_correct"] = (
                float((vo["online_isolated"] == int(k)).mean())
                if "online_isolated" in vo and len(vo) and vo["online_isolated"].notna().all()
                else np.nan
            )
            row["rmse"] = float(vo[col].mean()) if col and len(vo) else np.nan
            row["tilt"] = float(vo["tilt_peak_post"].mean()) if "tilt_peak_post" in vo and len(vo) else np.nan
            if v != ref and col:
                other = gv.set_index("realization")
                both = base.index.intersection(other.index)
                okb = (base.loc[both, "status"] == "ok") & (other.loc[both, "status"] == "ok")
                idx = both[okb.to_numpy()]
                pb = stats.paired_bootstrap(
                    other.loc[idx, col].to_numpy(float),
                    base.loc[idx, col].to_numpy(float),
                    "median",
                    level,
                    n_boot,
                    seed,
                )
                row.update({"d_rmse": pb["estimate"], "d_lo": pb["lo"], "d_hi": pb["hi"], "p": pb["pvalue"]})
            rows.append(row)
    return pd.DataFrame(rows)


def tolerance_summary(table: pd.DataFrame, modes: dict[str, str]) -> str:
    """Markdown lines: per variant, the faulty channel's tracking error, tilt and divergence over every cell."""
    if table.empty:
        return ""
    lines = []
    ref = table["variant"].iloc[0]
    for v, g in table.groupby("variant", sort=False):
        mode = modes.get(str(v), Reconfigure.OFF)
        on = g["online_correct"].dropna()
        lines.append(
            f"- `{v}` (reconfigure = {mode}): mean post-onset RMS error of the faulty channel "
            f"{g['rmse'].mean():.3g} m (cells {g['rmse'].min():.3g}–{g['rmse'].max():.3g}), largest tilt after onset "
            f"{g['tilt'].mean():.3g} rad, diverged {100 * g['diverged'].mean():.1f} % of the flights"
            + (f", isolated on-line correctly in {100 * on.mean():.1f} %" if len(on) else "")
            + (
                ""
                if v == ref
                else f"; against `{ref}` the paired median change of the RMS error is "
                f"{g['d_rmse'].median():+.3g} m (median over cells)"
            )
            + "."
        )
    return "\n".join(lines)
