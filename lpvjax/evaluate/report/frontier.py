"""The robustness frontier: per design, the false-alarm rate and the minimum detectable fault against the loop
variants (the uncertainty a real vehicle flies with), thresholds as the spec tuned them; intervals shown."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .common import fault_rows  # noqa: E402
from .plots import save_figure  # noqa: E402

__all__ = ["frontier_rows", "frontier_figure"]


def frontier_rows(metrics: pd.DataFrame, mdf: pd.DataFrame, sensors: Sequence[str]) -> pd.DataFrame:
    """One row per (design, variant): the fault-free false-alarm rate with its interval (``count/n``) and, per
    position sensor, the MDF with its interval (``inf``: not reached on the grid, ``nan``: no usable cell)."""
    fa = metrics[
        (metrics["metric"] == "false_alarm_rate")
        & (metrics["fault_sensor"] < 0)
        & (metrics["threshold_scale"] == 1.0)
    ]
    rows = []
    for (design, variant), f in fa.groupby(["design", "variant"], sort=False):
        r = f.sort_values("onset").iloc[0]
        row = {
            "design": design,
            "variant": variant,
            "far": r["value"],
            "far_lo": r["lo"],
            "far_hi": r["hi"],
            "far_count": r["count"],
            "far_n": r["n"],
        }
        for k, s in fault_rows(sensors, mdf):
            m = (
                mdf[
                    (mdf["design"] == design)
                    & (mdf["variant"] == variant)
                    & (mdf["fault_sensor"] == k)
                    & (mdf["sign"] > 0)
                ]
                if len(mdf)
                else mdf
            )
            v, lo, hi = (math.nan,) * 3
            if len(m):
                q = m.iloc[0]
                if q["status"] == "fitted":
                    v, lo, hi = q["mdf"], q["mdf_lo"], q["mdf_hi"]
                elif q["status"] == "below grid":  # drawn at the smallest magnitude with an arrow down
                    v, lo, hi = q["min_magnitude"], -math.inf, q["min_magnitude"]
                elif q["status"] == "above grid":
                    v, lo, hi = math.inf, q["max_magnitude"], math.inf
                elif q["status"] == "between grid points":
                    v, lo, hi = q["mdf_hi"], q["mdf_lo"], q["mdf_hi"]
            row.update({f"mdf_{s}": v, f"mdf_{s}_lo": lo, f"mdf_{s}_hi": hi})
        rows.append(row)
    return pd.DataFrame(rows)


def frontier_figure(
    rows: pd.DataFrame, sensors: Sequence[str], variants: Sequence[str], target: float, stem: Path
) -> list[Path]:
    """Two panels over the variants (in the grid's order): false alarms per flight (log scale, Wilson interval)
    and the MDF of every position sensor (one marker per sensor, bootstrap interval; an arrow up: not reached on
    the grid, a marker at the grid's smallest magnitude with an arrow down: at or below it)."""
    pos = [s for s in sensors if s != "psi"]
    designs = list(pd.unique(rows["design"]))
    x = np.arange(len(variants))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    width = 0.8 / max(len(designs), 1)
    vals = rows[[f"mdf_{s}{t}" for s in pos for t in ("", "_hi")]].to_numpy(float)
    top = max(float(vals[np.isfinite(vals)].max(initial=0.0)) * 1.25, 0.6)
    for i, d in enumerate(designs):
        r = rows[rows["design"] == d].set_index("variant").reindex(variants)
        off = (i - (len(designs) - 1) / 2) * width
        far = np.maximum(r["far"].to_numpy(float), 1e-3)
        a1.errorbar(
            x + off,
            far,
            yerr=[
                far - np.maximum(r["far_lo"].to_numpy(float), 1e-3),
                np.maximum(r["far_hi"].to_numpy(float) - far, 0),
            ],
            fmt="o",
            capsize=3,
            label=d,
        )
        for j, s in enumerate(pos):
            xs = x + off + (j - (len(pos) - 1) / 2) * width / (len(pos) + 1)
            v, lo, hi = (r[f"mdf_{s}{t}"].to_numpy(float) for t in ("", "_lo", "_hi"))
            shown = np.where(np.isinf(v), top, v)
            err_lo = np.where(np.isinf(lo), 0.0, shown - lo)
            err_hi = np.where(np.isinf(hi), 0.0, hi - shown)
            a2.errorbar(
                xs,
                shown,
                yerr=[np.maximum(err_lo, 0), np.maximum(err_hi, 0)],
                fmt="os^"[j % 3],
                capsize=2,
                color=f"C{i}",
                label=f"{d}: {s}",
                alpha=0.9,
            )
            for xx, vv, ll in zip(xs, v, lo):
                if np.isinf(vv):  # not reached on the grid
                    a2.annotate(
                        "",
                        (xx, top * 1.07),
                        (xx, top * 0.93),
                        arrowprops={"arrowstyle": "->", "color": f"C{i}"},
                    )
                elif np.isnan(vv):  # no usable cell (every flight pre-alarmed or diverged)
                    a2.text(xx, top * 0.02, "n/a", color=f"C{i}", fontsize=7, ha="center", rotation=90)
                elif np.isinf(ll):  # at or below the smallest magnitude
                    a2.annotate(
                        "", (xx, vv * 0.35), (xx, vv * 0.9), arrowprops={"arrowstyle": "->", "color": f"C{i}"}
                    )
    a1.axhline(target, color="k", lw=0.8, ls="--", label=f"target {target:.0%}")
    a1.set_yscale("log")
    a1.set_ylim(1e-3 * 0.7, 1.3)
    a1.set_ylabel("fault-free flights with a false alarm")
    a2.set_ylabel("minimum detectable bias (m)")
    a2.set_ylim(0, top * 1.12)
    for ax in (a1, a2):
        ax.set_xticks(x, variants, rotation=30, ha="right")
        ax.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.legend(fontsize=7, ncol=2)
    a1.set_title("false alarms (thresholds as tuned; 0 drawn at 1e-3)")
    a2.set_title("MDF per position sensor (arrow up: not reached; down: at or below)")
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
