"""Detection delay against fault magnitude: the median delay of the detected flights with its interquartile
range and the bootstrap interval of the median, per sensor, for the GOS and the baselines flown on the same
flights (figures/delay_vs_magnitude_<type>.png, for fault types with several magnitudes)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from ...choices import Detector
from . import plots
from .common import as_panels, select_variant
from .panels import curve_styles, dodged, figure_legend, signed_label, style_of

__all__ = ["delay_cells", "plot_delay_vs_magnitude", "delay_vs_magnitude_figure"]

#: The cell metrics a delay point reads: the median (with its bootstrap interval), the quartiles, and the
#: detection rate (whose ``n`` is the cell's evaluable flights).
_DELAY = ("delay_median", "delay_p25", "delay_p75")


def delay_cells(metrics: pd.DataFrame, group: str = "curve") -> pd.DataFrame:
    """One row per ``group`` value and magnitude of tidy cell metrics: ``median``, ``median_lo``,
    ``median_hi`` (its bootstrap interval), ``p25``, ``p75``, ``detected`` (the flights behind the delays)
    and ``evaluable`` (the detection rate's ``n``)."""
    rows: dict[tuple, dict[str, Any]] = {}
    for r in metrics[metrics["metric"].isin(_DELAY + ("detection_rate",))].to_dict("records"):
        key = (r[group], float(r["magnitude"]))
        d = rows.setdefault(key, {group: key[0], "magnitude": key[1]})
        what = str(r["metric"])
        if what == "detection_rate":
            d["evaluable"] = float(r["n"])
        elif what == "delay_median":
            d.update(
                median=float(r["value"]),
                median_lo=float(r["lo"]),
                median_hi=float(r["hi"]),
                detected=float(r["n"]),
            )
        else:
            d[what.removeprefix("delay_")] = float(r["value"])
    cols = [group, "magnitude", "median", "median_lo", "median_hi", "p25", "p75", "detected", "evaluable"]
    return pd.DataFrame(list(rows.values()), columns=cols)


def plot_delay_vs_magnitude(
    cells: pd.DataFrame,
    ax=None,
    group: str = "curve",
    need: int = 1,
    styles: Mapping[str, Mapping] | None = None,
    front: Sequence[str] = (),
    step: float | None = None,
    unit: str = "",
    legend: bool = True,
) -> dict:
    """Median detection delay vs |magnitude| (log axis), one curve per ``group`` value of :func:`delay_cells`.

    A cell is drawn where it has at least ``need`` evaluable flights (fewer: n/a in the tables) and a
    detected flight; with :data:`plots.BOX_MIN` or more detected flights as a marker on the curve with the
    interquartile band (flights) and the bootstrap interval of the median (error bar), with fewer as a cross,
    off the curve (the median of a handful).  Curves are moved sideways by their style's ``dx`` (points), as on
    the detection figure.  With ``step`` (s) the delay axis is symmetric-log, linear below one step (delays
    fall on steps; 0 s is a common median).

    Returns
    -------
    dict
        ``"lines"`` (label -> the curve's Line2D), ``"few"`` (label -> the crosses' Line2D).
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    lines, few = {}, {}
    groups = list(cells.groupby(group, sort=True))
    for idx, (lab, g) in enumerate(groups):
        lab = str(lab)
        st = style_of(lab, idx, len(groups), styles)
        tr = dodged(ax, st["dx"])
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        ok = (g["evaluable"].to_numpy(float) >= need) & (g["detected"].to_numpy(float) > 0)
        full = g[ok & (g["detected"].to_numpy(float) >= plots.BOX_MIN)]
        thin = g[ok & (g["detected"].to_numpy(float) < plots.BOX_MIN)]
        z = 3 if lab in front else 2
        if len(full):
            x, y = full["_m"].to_numpy(float), full["median"].to_numpy(float)
            (ln,) = ax.plot(
                x,
                y,
                marker=st["marker"],
                ms=4,
                color=st["color"],
                mfc=st.get("mfc"),
                ls=st["ls"],
                label=lab,
                zorder=z,
                transform=tr,
            )
            ax.fill_between(x, full["p25"], full["p75"], color=st["color"], alpha=0.15, lw=0, transform=tr)
            lo, hi = full["median_lo"].to_numpy(float), full["median_hi"].to_numpy(float)
            have = np.isfinite(lo) & np.isfinite(hi)
            if have.any():
                err = np.vstack([y - lo, hi - y])[:, have].clip(min=0.0)
                ax.errorbar(
                    x[have],
                    y[have],
                    yerr=err,
                    fmt="none",
                    ecolor=st["color"],
                    elinewidth=0.9,
                    capsize=2,
                    zorder=z,
                    transform=tr,
                )
            lines[lab] = ln
        if len(thin):
            (fx,) = ax.plot(
                thin["_m"],
                thin["median"],
                "x",
                ms=5,
                color=st["color"],
                ls="none",
                zorder=z,
                transform=tr,
                label=None if len(full) else lab,
            )
            few[lab] = fx
    xs = cells["magnitude"].abs()
    if (xs > 0).any():
        ax.set_xscale("log")
    plots.magnitude_ticks(ax, cells["magnitude"])
    ax.tick_params(axis="x", labelrotation=45, labelsize=8)
    vals = cells[["median", "p75", "median_hi"]].to_numpy(float)
    top = float(np.nanmax(vals)) if np.isfinite(vals).any() else 1.0
    if step:
        ax.set_yscale("symlog", linthresh=step, linscale=0.6)
        ax.yaxis.set_major_formatter(FuncFormatter(plots.plain_tick))
        ax.set_ylim(-0.5 * step, max(top, step) * 2.0)
    else:
        ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)
    ax.set_ylabel("detection delay (s)" + (f", steps of {step:g} s" if step else ""))
    ax.set_xlabel(f"fault magnitude |m| ({unit})" if unit else "fault magnitude |m|")
    ax.grid(alpha=0.3, which="major")
    if legend and (lines or few):
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return {"lines": lines, "few": few}


def delay_vs_magnitude_figure(
    metrics: pd.DataFrame,
    others: pd.DataFrame | None,
    ft: str,
    panels: Sequence,
    v0: Mapping,
    need: int,
    step: float | None,
    level: float,
    vnote: str,
    figdir: Path,
    files: list[Path],
) -> list[tuple[str, str]]:
    """figures/delay_vs_magnitude_<ft>.png (one panel per fault target of ``panels``, ``(code, name)``) and its
    caption, for a fault type with at
    least two magnitudes (by size) in the GOS's cells ``metrics``; ``others``: the baselines' cell metrics,
    overlaid (same flights).  Nothing for a type with one magnitude."""
    panels = as_panels(panels)
    sel = lambda t: t[(t["fault_type"] == ft) & (t["fault_sensor"] >= 0)]  # noqa: E731
    gos = sel(metrics)
    gos = select_variant(gos, dict(v0)) if v0 else gos
    if gos["magnitude"].abs().nunique() < 2:
        return []
    base = sel(others) if others is not None and len(others) else gos.iloc[0:0]
    base = select_variant(base, dict(v0)) if v0 and len(base) else base
    both = bool((gos["magnitude"] < 0).any() and (gos["magnitude"] > 0).any())
    overlay = len(base) > 0

    def series(t: pd.DataFrame) -> pd.Series:
        det = t["detector"].astype(str) if "detector" in t else pd.Series(Detector.GOS.value, index=t.index)
        return det.where(det == Detector.GOS.value, det + " (baseline, same flights)")

    allm = pd.concat([gos, base], ignore_index=True)
    allm = allm.assign(series=series(allm))
    allm = allm.assign(
        curve=[signed_label(s, bool(m < 0), both) for s, m in zip(allm["series"], allm["magnitude"])]
    )
    styles = curve_styles(sorted(allm["series"].unique()), both)
    front = [signed_label(Detector.GOS.value, neg, both) for neg in (False, True)]
    p = len(panels)
    ncol = min(p, 2)
    nrow = int(math.ceil(p / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 3.6 * nrow), squeeze=False)
    for i, (k, name) in enumerate(panels):
        ax = axs.flat[i]
        cells = delay_cells(allm[allm["fault_sensor"] == k])
        unit = plots.magnitude_unit(name, ft)
        drawn = (
            plot_delay_vs_magnitude(
                cells, ax=ax, need=need, styles=styles, front=front, step=step, unit=unit, legend=False
            )
            if len(cells)
            else {}
        )
        if not (drawn.get("lines") or drawn.get("few")):  # an empty panel says why (it has no data to cover)
            ax.text(
                0.5,
                0.5,
                f"no delay: no cell with {need} evaluable flights and a detection",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                color="0.3",
            )
        ax.set_title(f"{ft} fault on {name}")
    for ax in list(axs.flat)[p:]:
        ax.set_visible(False)
    fig.tight_layout()
    cross = Line2D([], [], marker="x", color="0.3", ls="none", ms=5)
    figure_legend(
        fig, axs.flat, extra=[(cross, f"×: fewer than {plots.BOX_MIN} detected flights (their median)")]
    )
    files += plots.save_figure(fig, figdir / f"delay_vs_magnitude_{ft}")
    return [
        (
            f"Median detection delay (s after onset, detected flights) vs |fault magnitude|, {ft} faults{vnote}, "
            + ("the GOS and the baselines flown on the same flights, " if overlay else "")
            + f"per faulty sensor: band, the interquartile range of the detected flights' delays; bars, the "
            f"{level:.0%} bootstrap interval of the median; a cross where fewer than {plots.BOX_MIN} flights were "
            f"detected. Cells with fewer than {need} evaluable flights, or none detected, have no point (the "
            "detection figure gives their rates); missed flights have no delay, so a curve is conditional on "
            "detection"
            + (
                f". Delays fall on simulation steps ({step:g} s): the delay axis is symmetric-log, linear below one "
                "step, so that a median of 0 s (detection at the onset sample) stays on the axis"
                if step
                else ""
            )
            + ("; filled markers: m > 0, hollow: m < 0" if both else "")
            + "; the curves are set a few points apart sideways so that coinciding points stay visible",
            f"figures/delay_vs_magnitude_{ft}.png",
        )
    ]
