"""The sweep report's figures: detection, delay, confusion, ROC, tracking, calibration, frontier and tolerance
figures of a finished :class:`lpvjax.evaluate.run.SweepRun`, each saved with :func:`lpvjax.evaluate.report.plots.save_figure`
and captioned for report.md (:func:`write_figures`, :func:`frontier_figures`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd

from ...choices import FaultType, Reconfigure, values
from ..decisions import metrics as M
from ..decisions.roc import same_value
from ..decisions.tolerance import reconfiguring, tolerance_table
from . import plots
from .common import (
    VARIANT,
    as_panels,
    detection_window,
    fault_rows,
    select_variant,
    variant_label,
    variants_of,
)
from .delay_magnitude import delay_vs_magnitude_figure
from .frontier import frontier_figure, frontier_rows
from .panels import curve_styles, figure_legend, signed_label
from .plots import fmt_magnitude, magnitude_unit, sensor_unit
from .tolerance_plot import plot_tolerance

__all__ = [
    "write_figures",
    "frontier_figures",
    "detection_figure",
    "delay_figure",
    "tracking_figure",
    "roc_figure",
    "confusion_figure",
    "calibration_figure",
    "tolerance_figure",
]


def write_figures(
    run: Any,
    sensors: Sequence[str],
    curves: pd.DataFrame,
    aucs: pd.DataFrame,
    conf: pd.DataFrame,
    need: int,
    figdir: Path,
    files: list[Path],
    others: pd.DataFrame | None = None,
    mdf: pd.DataFrame | None = None,
) -> list[tuple[str, str]]:
    """Write the report's figures into ``figdir`` (appended to ``files``); their captions and paths.
    ``others``: the baseline detectors' cell metrics, overlaid on the detection and delay figures (same
    flights); ``mdf``: the GOS's minimum detectable faults, marked on the detection figure."""
    spec, decided, metrics = run.spec, run.decided, run.metrics
    variants = variants_of(metrics)
    varying = [k for k in VARIANT if len({str(v[k]) for v in variants}) > 1]
    v0 = variants[0] if variants else {}
    vnote = f" ({variant_label(v0, varying)})" if varying else ""
    ftypes = sorted(metrics.loc[metrics["fault_sensor"] >= 0, "fault_type"].unique())
    figs: list[tuple[str, str]] = []
    win = detection_window(decided, spec.after_end)
    step = _sim_step(spec, v0)
    for ft in ftypes:
        panels = figure_panels(sensors, metrics[metrics["fault_type"] == ft])
        ncol = min(len(panels), 2)
        nrow = int(math.ceil(len(panels) / ncol))
        figs += detection_figure(
            metrics, ft, panels, variants, varying, spec, need, figdir, files, ncol, nrow, others, mdf
        )
        dv = (
            select_variant(decided[decided["fault_type"] == ft], v0)
            if v0
            else decided[decided["fault_type"] == ft]
        )
        figs += delay_figure(dv, ft, panels, win, need, vnote, figdir, files, ncol, nrow, step)
        figs += delay_vs_magnitude_figure(
            metrics, others, ft, panels, v0, need, step, spec.level, vnote, figdir, files
        )
        figs += confusion_figure(conf, ft, sensors, v0, vnote, figdir, files)
        if len(curves):
            figs += roc_figure(
                curves, aucs, decided, metrics, need, ft, panels, v0, varying, win, figdir, files, ncol, nrow
            )
    figs += calibration_figure(run, metrics, spec, figdir, files)
    tracked = list(next(iter(run.designs.values())).tracked)
    if tracked:
        figs += tracking_figure(decided, tracked, sensors, v0, ftypes, need, vnote, figdir, files)
    figs += tolerance_figure(run, sensors, figdir, files)
    return figs


def figure_panels(sensors: Sequence[str], cells: pd.DataFrame) -> list[tuple[int, str]]:
    """The panels of a per-sensor figure, as ``(fault target code, name)``: every sensor of the design, and the
    IMU's channels the ``cells`` fault; only the targets the cells fault when they fault the IMU (a sweep of the
    IMU's faults draws no empty panel for each sensor)."""
    rows = fault_rows(sensors, cells)
    codes = set(cells["fault_sensor"].astype(int)) if "fault_sensor" in cells.columns else set()
    if any(k >= len(sensors) for k, _ in rows):
        return [(k, s) for k, s in rows if k in codes]
    return rows


def _sim_step(spec: Any, v0: dict) -> float | None:
    """The simulation step (s) of the figures' variant, the resolution of every delay (``None``: unknown)."""
    of = getattr(spec, "variant_scenario", None)
    if of is None:
        return None
    dt = of(str(v0.get("variant", "default"))).get("dt")
    if dt is None:
        from ...sim.scenarios import Scenario  # the scenario's default step

        dt = Scenario.__dataclass_fields__["dt"].default
    return float(dt)


def frontier_figures(
    run: Any, sensors: Sequence[str], mdf: pd.DataFrame, figdir: Path, files: list[Path]
) -> list[tuple[str, str]]:
    """The robustness frontier (several loop variants): false alarms and MDF per variant, one colour per design."""
    m = run.metrics
    present = set(m["variant"])
    variants = [v for v in (run.spec.grid or {}).get("variant", []) if v in present] or sorted(present)
    if len(variants) < 2 or not (m["fault_sensor"] < 0).any():
        return []
    rows = frontier_rows(
        m[m["fault_type"].isin([FaultType.NONE, FaultType.BIAS])],
        mdf[mdf["fault_type"] == FaultType.BIAS] if len(mdf) else mdf,
        sensors,
    )
    if not len(rows):
        return []
    figdir.mkdir(parents=True, exist_ok=True)
    files += frontier_figure(rows, sensors, variants, run.spec.far, figdir / "frontier")
    tuned = getattr(run.spec, "tune_variant", None)
    return [
        (
            f"Robustness frontier: per loop variant and design, the fault-free flights with a false alarm (Wilson "
            f"interval; thresholds tuned on `{tuned or 'each variant'}`) and the minimum detectable bias of each "
            "position sensor (bootstrap interval; a marker at the smallest magnitude: at or below it; an arrow "
            "at the top: not reached on the grid; no marker: no usable cell, every flight pre-alarmed or "
            "diverged)",
            "figures/frontier.png",
        )
    ]


def delay_figure(dv, ft, panels, win, need, vnote, figdir, files, ncol, nrow, step=None):
    """Detection delays per fault magnitude, one panel per faulty sensor (fault type ``ft``; ``panels``:
    :func:`figure_panels`); ``step``: the simulation step (s), the delays' resolution (a symmetric-log delay
    axis, linear below one step)."""
    panels = as_panels(panels)
    p = len(panels)
    fig, axs = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 3.8 * nrow), squeeze=False)
    for i, (k, name) in enumerate(panels):
        ax = axs.flat[i]
        unit = magnitude_unit(name, ft)
        plots.plot_delay_distributions(
            dv[dv["fault_sensor"] == k],
            ax=ax,
            group="magnitude",
            censor=win,
            unit=unit,
            min_n=need,
            step=step,
        )
        ax.set_title(f"{ft} fault on {name}")
    for ax in list(axs.flat)[p:]:
        ax.set_visible(False)
    fig.tight_layout()
    files += plots.save_figure(fig, figdir / f"delay_{ft}")
    return [
        (
            f"Detection delay (s after onset) per fault magnitude, {ft} faults{vnote}: boxes over the "
            f"detected flights (whiskers 5–95 %, circles beyond), each flight a point where fewer than "
            f"{plots.BOX_MIN} were detected, each labelled detected/evaluable flights; missed flights are "
            f"censored at the end of the detection window ({win:g} s after onset, dashed) and not drawn; "
            f'magnitudes with nothing to draw keep their place, labelled "all diverged", "n/a" (fewer '
            f'than {need} evaluable flights) or "none detected". Alarms fall on samples, so delays are '
            + (
                f"quantised to the simulation step ({step:g} s): a box of fast detections collapses onto one or "
                f"two steps, and the delay axis is symmetric-log, linear below one step ({step:g} s), so that "
                "0 s, one step and ten steps stay apart"
                if step
                else "quantised to the simulation step: a box of fast detections collapses onto one or two steps"
            ),
            f"figures/delay_{ft}.png",
        )
    ]


def tracking_figure(decided, tracked, sensors, v0, ftypes, need, vnote, figdir, files):
    """Tracking error vs fault magnitude, one panel per tracked output (the fault-free twins in grey)."""
    fig, axs = plt.subplots(1, len(tracked), figsize=(3.9 * len(tracked), 3.8), squeeze=False)
    # one fault type: magnitudes of different types (m, m/s, relative) on one axis would read as one curve
    ft = FaultType.BIAS if FaultType.BIAS in ftypes else (ftypes[0] if ftypes else FaultType.BIAS)
    decided = decided[(decided["fault_sensor"] < 0) | (decided["fault_type"] == ft)]
    dv = select_variant(decided, v0) if v0 else decided
    dv = (
        pd.concat(
            [dv, decided[(decided["fault_sensor"] < 0) & same_value(decided["onset"], v0.get("onset"))]]
        ).drop_duplicates(subset=["point_hash", "realization"])
        if v0
        else dv
    )
    for ax, s in zip(axs.flat, tracked):
        plots.plot_tracking_errors(
            dv,
            s,
            ax=ax,
            names=sensors,
            unit=sensor_unit(s),
            min_n=need,
            magnitude_unit=_unit_text(
                [n for _, n in figure_panels(sensors, dv[dv["fault_sensor"] >= 0])], ft
            ),
            legend=False,
        )
        ax.set_title(f"{s} tracking")
    fig.tight_layout()
    figure_legend(fig, axs.flat)  # one legend, under the panels (the same curves in each)
    files += plots.save_figure(fig, figdir / "tracking")
    other = [f for f in ftypes if f != ft]
    return [
        (
            f"Tracking error (RMSE over the post-onset window [onset, T]) vs fault magnitude, {ft} faults"
            + (f" (the other types, {', '.join(other)}: section Tracking of this report)" if other else "")
            + ": median and "
            "interquartile band over the valid flights per faulty sensor; grey: the fault-free twins over "
            "the same window [onset, T]; cells with fewer than "
            f"{need} valid flights left out (their flights diverged){vnote}",
            "figures/tracking.png",
        )
    ]


def tolerance_figure(run, sensors, figdir, files):
    """The loop variants with and without the on-line supervisor (only when the sweep has such variants)."""
    names = list(pd.unique(run.decided["variant"]))
    if len(names) < 2 or all(m == Reconfigure.OFF for m in reconfiguring(run.spec.variants, names).values()):
        return []
    tracked = list(next(iter(run.designs.values())).tracked)
    t = tolerance_table(run.decided, sensors, tracked, run.spec.level, run.spec.seed)
    out = []
    types = list(pd.unique(t["fault_type"])) if len(t) else []
    for ft in types:  # one figure per fault type (``tolerance.png`` when the sweep has biases only)
        name = "tolerance" if types == [FaultType.BIAS] else f"tolerance_{ft}"
        fig = plot_tolerance(t[t["fault_type"] == ft], sensors, ft)
        files += plots.save_figure(fig, figdir / name)
        out.append(
            (
                f"Fault tolerance per faulty sensor, {ft} faults: top, mean post-onset RMS tracking error of the "
                "faulty sensor's channel (log scale); bottom, mean largest tilt after onset; one line per loop "
                "variant (valid flights; x on the axis: every flight of the cell diverged). Same faults and seeds "
                'in every variant; the table of the section "Fault tolerance" gives the paired differences',
                f"figures/{name}.png",
            )
        )
    return out


def _sign_label(neg: bool, both: bool) -> str:
    return ("m < 0" if neg else "m > 0") if both else ""


def _unit_text(sensors, ft) -> str:
    """``m for x, y, z; rad for psi`` (or the one unit shared by every sensor)."""
    units: dict = {}
    for s in sensors:
        units.setdefault(magnitude_unit(s, ft) or "-", []).append(s)
    if len(units) == 1:
        return next(iter(units))
    return "; ".join(f"{u} for {_names_text(v)}" for u, v in units.items())


def _names_text(names: Sequence[str]) -> str:
    """``x, y, z``; the IMU's accelerometer or gyro channels as ``accelerometer`` / ``gyro`` (titles stay short)."""
    for prefix, word in (("imu.a", "accelerometer"), ("imu.g", "gyro")):
        if all(str(n).startswith(prefix) for n in names):
            return word
    return ", ".join(names)


def _baseline_curves(others, ft: str, k: int, v: dict, neg: bool) -> list[pd.DataFrame]:
    """The baseline detectors' detection-rate cells of one panel (sensor ``k``, variant ``v``, sign), one curve
    each, labelled by the detector (the diverged panel gets the GOS's alone: the flights are the same)."""
    if others is None or not len(others):
        return []
    o = select_variant(
        others[
            (others["fault_type"] == ft)
            & (others["fault_sensor"] == k)
            & (others["metric"] == "detection_rate")
        ],
        v,
    )
    o = o[(o["magnitude"] < 0) == neg]
    return [g.assign(curve=f"{det} (baseline, same flights)") for det, g in o.groupby("detector", sort=True)]


def _detection_parts(
    mft, others, ft, k, variants, varying, spec, both, overlay
) -> list[tuple[str, bool, pd.DataFrame]]:
    """The curves of sensor ``k``'s detection panel: ``(series, negative sign, cells)`` per variant and sign, the
    baselines' beside the GOS's when they are overlaid (one variant)."""
    ms = mft[mft["fault_sensor"] == k]
    out = []
    for v in variants:
        m = select_variant(ms, v)
        for neg in [False, True] if both else [False]:
            mm = m[(m["magnitude"] < 0) == neg]
            if mm.empty:
                continue
            if overlay:
                out.append((f"gos, {spec.level:.0%} {spec.method} band", neg, mm))
                out += [(str(g["curve"].iloc[0]), neg, g) for g in _baseline_curves(others, ft, k, v, neg)]
            else:
                out.append(
                    (
                        variant_label(v, varying) or f"detection rate, {spec.level:.0%} {spec.method} band",
                        neg,
                        mm,
                    )
                )
    return out


def _panel_mdf(mdf, ft, k, v, both, signs) -> list[tuple[str, dict]]:
    """The GOS's minimum detectable faults of sensor ``k``'s panel (variant ``v``), one per sign drawn."""
    if mdf is None or not len(mdf) or v is None:
        return []
    r = select_variant(mdf[(mdf["fault_type"] == ft) & (mdf["fault_sensor"] == k)], v)
    out = []
    for sign, neg in ((1, False), (-1, True)):
        if neg in signs:
            out += [(_sign_label(neg, both), row) for row in r[r["sign"] == sign].to_dict("records")]
    return out


def detection_figure(
    metrics, ft, panels, variants, varying, spec, need, figdir, files, ncol, nrow, others=None, mdf=None
):
    panels = as_panels(panels)
    fig = plt.figure(figsize=(5.6 * ncol, 5.0 * nrow))
    # per row of sensors: the rate panel, the diverged panel, and a spacer for the tick labels and x label
    gs = fig.add_gridspec(3 * nrow, ncol, height_ratios=[3, 1.1, 0.75] * nrow, hspace=0.12)
    mft = metrics[metrics["fault_type"] == ft]
    both = bool((mft["magnitude"] < 0).any() and (mft["magnitude"] > 0).any())
    overlay = others is not None and len(others) > 0 and len(variants) == 1
    parts_of = [
        _detection_parts(mft, others, ft, k, variants, varying, spec, both, overlay) for k, _ in panels
    ]
    # one style per series and sign for the whole figure: a panel missing a curve shifts no colour
    styles = curve_styles(sorted({s for parts in parts_of for s, _, _ in parts}), both)
    gos = f"gos, {spec.level:.0%} {spec.method} band"
    for i, parts in enumerate(parts_of):
        k, name = panels[i]
        r, c = divmod(i, ncol)
        ax = fig.add_subplot(gs[3 * r, c])
        dax = fig.add_subplot(gs[3 * r + 1, c], sharex=ax)
        unit = magnitude_unit(name, ft)
        if parts:
            allm = pd.concat([g.assign(curve=signed_label(s, neg, both)) for s, neg, g in parts])
            plots.plot_detection_vs_magnitude(
                allm,
                ax=ax,
                group="curve",
                min_n=need,
                unit=unit,
                diverged_ax=dax,
                target=spec.detection_target,
                front=[signed_label(gos, neg, both) for neg in (False, True)],
                styles=styles,
                mdf=_panel_mdf(
                    mdf, ft, k, variants[0] if len(variants) == 1 else None, both, {n for _, n, _ in parts}
                ),
                mdf_who="gos" if overlay else "",
                note_names=(  # the detector's name alone: the legend describes the curve
                    {
                        signed_label(s, neg, both): signed_label(s.split(" (")[0].split(",")[0], neg, both)
                        for s, neg, _ in parts
                    }
                    if overlay
                    else None
                ),
                legend=False,
            )
            if (
                allm["magnitude"].abs() > 0
            ).any():  # a stuck fault has no magnitude: one point at 0, linear axis
                ax.set_xscale("log")
            plots.magnitude_ticks(ax, allm["magnitude"])
            dax.tick_params(axis="x", labelrotation=45, labelsize=8)
        ax.tick_params(labelbottom=False)
        ax.set_title(f"{ft} fault on {name}")
    fig.subplots_adjust(left=0.07, right=0.98, top=0.96, bottom=0.0, wspace=0.22)
    figure_legend(fig, fig.axes)  # one legend, under the panels: none covers a curve
    files += plots.save_figure(fig, figdir / f"detection_{ft}")
    return [
        (
            f"Detection rate vs |fault magnitude|, {ft} faults, every sensor (upper panels: rate over the evaluable "
            f"flights with its {spec.level:.0%} {spec.method} band; dotted: target {spec.detection_target:g}; "
            f'grey "n/a": fewer than {need} evaluable flights, no rate shown. Lower panels: the share of all '
            "flights that diverged (the state ran away; the wider loss of control is in Key results), with its band"
            + (
                "; the baseline detectors flown on the same flights are overlaid, their thresholds tuned to the same "
                "false-alarm target"
                if overlay
                else ""
            )
            + (
                "; filled markers on solid lines: m > 0, hollow markers on dashed lines: m < 0 (one colour per "
                "detector or variant)"
                if both
                else ""
            )
            + ". The curves are set a few points apart sideways so that coinciding points stay visible. "
            + (
                f"Dash-dotted line and shaded span: the {'GOS ' if overlay else ''}minimum detectable fault "
                f"(logistic fit) and its {spec.level:.0%} parametric-bootstrap interval, hatched: bracketed by two "
                "grid points; the note above the rates gives it, or says it is at or below the smallest magnitude "
                "or not reached (section Minimum detectable fault; mdf.csv holds every detector's)"
                if mdf is not None and len(variants) == 1
                else ""
            )
            + ")",
            f"figures/detection_{ft}.png",
        )
    ]


def confusion_figure(conf, ft, sensors, v0, vnote, figdir, files):
    c = conf[conf["fault_type"] == ft]
    if v0:
        c = select_variant(c, v0, [k for k in VARIANT if k in c.columns])
    mags = sorted(c["magnitude"].unique(), key=lambda m: (abs(m), m))
    if not mags:
        return []
    ncol = min(4, len(mags))
    nrow = int(math.ceil(len(mags) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    im = None
    ulab = _unit_text(
        [name for _, name in figure_panels(sensors, pd.DataFrame({"fault_sensor": c["true"]}))], ft
    )
    for ax, mag in zip(axs.flat, mags):
        cw = M.confusion_wide(c[c["magnitude"] == mag], labels=sensors)
        im = plots.plot_confusion(cw, ax=ax, colorbar=False)
        sized = ft not in values(FaultType) or FaultType(ft).has_magnitude
        ax.set_title(f"m = {mag:g} ({ulab})" if sized else f"{ft} (no magnitude)", fontsize=9)
    spare = list(axs.flat)[len(mags) :]
    for ax in spare:
        ax.set_visible(False)
    fig.tight_layout()
    if im is not None:
        if spare:  # the colorbar in the first empty panel
            spare[0].set_visible(True)
            spare[0].axis("off")
            cax = spare[0].inset_axes([0.05, 0.1, 0.07, 0.8])
            fig.colorbar(im, cax=cax, label="fraction of the row's flights")
        else:
            fig.colorbar(im, ax=list(axs.flat), shrink=0.8, label="fraction of the row's flights")
    files += plots.save_figure(fig, figdir / f"confusion_{ft}")
    return [
        (
            f"Decisions per fault magnitude, {ft} faults{vnote}: rows the "
            "faulty sensor, columns the decision — a sensor, none (no new alarm), unknown (signature matches no "
            "column), pre-alarmed (false alarm before onset: no decision counted), diverged (the state ran away; loss of control, diverged or more than 10 m off, is in Key results); "
            "numbers are flights, colour the fraction of the row",
            f"figures/confusion_{ft}.png",
        )
    ]


def roc_figure(curves, aucs, decided, metrics, need, ft, panels, v0, varying, win, figdir, files, ncol, nrow):
    panels = as_panels(panels)
    # a cell the tables call n/a (fewer than ``need`` evaluable flights) gets no curve: a handful of flights
    # draws a perfect-looking one; it is named on its panel instead
    p = len(panels)
    det = metrics[(metrics["metric"] == "detection_rate") & (metrics["fault_type"] == ft)]
    # room on the right of each panel for its legend (AUC per magnitude), outside the curves
    fig, axs = plt.subplots(nrow, ncol, figsize=(7.6 * ncol, 3.9 * nrow), squeeze=False)
    a_ex = aucs[aucs["metric"] == "auc"] if len(aucs) else aucs
    # one colour per magnitude of the fault type, the same on every panel
    grid = sorted(curves.loc[curves["fault_type"] == ft, "magnitude"].unique(), key=lambda m: (abs(m), m))
    color = {float(m): f"C{i % 10}" for i, m in enumerate(grid)}
    ops = aucs[aucs["metric"].isin(["roc_op_fpr", "roc_op_tpr"])] if len(aucs) else aucs
    n_free = (
        int((select_variant(decided[decided["fault_sensor"] < 0], v0)["status"] == "ok").sum()) if v0 else 0
    )
    for i, (k, name) in enumerate(panels):
        ax = axs.flat[i]
        cs, au, op, col = {}, {}, {}, {}
        sel = (curves["fault_type"] == ft) & (curves["fault_sensor"] == k)
        unit = magnitude_unit(name, ft)
        few: list[str] = []
        for mag in sorted(curves.loc[sel, "magnitude"].unique(), key=lambda m: (abs(m), m)):
            n_ev = select_variant(det[(det["fault_sensor"] == k) & (det["magnitude"] == mag)], v0)["n"]
            if len(n_ev) and float(n_ev.iloc[0]) < need:
                few.append(f"{fmt_magnitude(mag, unit)} ({int(n_ev.iloc[0])})")
                continue
            c = select_variant(curves[sel & (curves["magnitude"] == mag) & (curves["source"] == "exact")], v0)
            key = (a_ex["fault_type"] == ft) & (a_ex["fault_sensor"] == k) & (a_ex["magnitude"] == mag)
            a = select_variant(a_ex[key], v0)
            if len(c):
                lab = f"m = {fmt_magnitude(mag, unit)}"
                cs[lab] = c
                col[lab] = color.get(float(mag))
                au[lab] = float(a["value"].iloc[0]) if len(a) else math.nan
                o = select_variant(
                    ops[(ops["fault_type"] == ft) & (ops["fault_sensor"] == k) & (ops["magnitude"] == mag)],
                    v0,
                )
                if len(o) == 2:
                    op[lab] = (
                        float(o.loc[o["metric"] == "roc_op_fpr", "value"].iloc[0]),
                        float(o.loc[o["metric"] == "roc_op_tpr", "value"].iloc[0]),
                    )
        plots.plot_roc(
            cs,
            ax=ax,
            aucs=au,
            op_points=op,
            xlabel=f"P(alarm in [onset, T]) of a fault-free flight ({win:g} s window)",
            colors=col,
        )
        ax.set_xscale("symlog", linthresh=1.0 / max(n_free, 10))
        ax.set_xlim(0.0, 1.0)
        ax.set_title(f"ROC, {ft} on {name}")
        if few:  # beside the axes, under the legend: over the plot it would cross the curves
            ax.text(
                1.02,
                0.0,
                textwrap.fill(f"no curve, < {need} evaluable flights: m = " + ", ".join(few), 34),
                transform=ax.transAxes,
                ha="left",
                va="bottom",
                fontsize=7,
            )
    for ax in list(axs.flat)[p:]:
        ax.set_visible(False)
    fig.tight_layout()
    files += plots.save_figure(fig, figdir / f"roc_{ft}")
    vl = variant_label(v0, varying)
    return [
        (
            f"ROC curves (exact, threshold scale swept), {ft} faults{', ' + vl if vl else ''}. Both axes are "
            f"probabilities of an alarm (any residual) in the post-onset window [onset, T] ({win:g} s): y for the "
            "faulty flights, x for their fault-free twins over the same window (same seeds, split at the same "
            f"onset; {n_free} flights, so the x axis is linear below 1/{max(n_free, 10)}) — not a per-flight "
            "false-alarm rate over [eval_start, T], and not the detection rule (which sets pre-alarmed flights "
            "apart and counts only the residuals that respond to the fault). Black-edged dots: the tuned "
            f"thresholds (scale 1). A fault too small to matter gives AUC ≈ 0.5. Cells with fewer than {need} "
            "evaluable flights (n/a in the tables) get no curve; their magnitudes are named on the panel",
            f"figures/roc_{ft}.png",
        )
    ]


def calibration_figure(run, metrics, spec, figdir, files):
    calib = []
    for key, th in run.thresholds.items():
        cal = th.get("calibration") or []
        for c in cal:
            calib.append(
                {
                    "label": f"held-out flights ({key}), thresholds re-tuned per target",
                    "target": c["target"],
                    "far": c["far"],
                    "lo": c["lo"],
                    "hi": c["hi"],
                }
            )
        val = th.get("validation")
        if val and not cal:
            calib.append(
                {
                    "label": f"held-out flights ({key})",
                    "target": val["target"],
                    "far": val["far"],
                    "lo": val["lo"],
                    "hi": val["hi"],
                }
            )
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    if spec.threshold_file is None:
        # twins at different onsets are the same flights (common seeds): one calibration point each
        for _, r in fa.drop_duplicates(
            subset=["design", "persistence", "disturbance", "threshold_scale", "variant"]
        ).iterrows():
            if r["threshold_scale"] == 1.0:
                calib.append(
                    {
                        "label": f"sweep fault-free flights ({r['design']}, persistence {r['persistence']}; "
                        f"{int(r['count'])}/{int(r['n'])})",
                        "target": spec.far,
                        "far": r["value"],
                        "lo": r["lo"],
                        "hi": r["hi"],
                    }
                )
    if not calib:
        return []
    fig, ax = plt.subplots(figsize=(6, 4.8))
    plots.plot_far_calibration(pd.DataFrame(calib), ax=ax)
    files += plots.save_figure(fig, figdir / "far_calibration")
    return [
        (
            "False-alarm calibration: per-flight target vs achieved rate with its interval. Held-out flights: the "
            "thresholds re-tuned for each target on the same tuning flights, checked on fresh seeds; the sweep's "
            "fault-free flights at the operating target. A point with no false alarm is drawn as its upper "
            "bound (arrow down), not at a made-up value",
            "figures/far_calibration.png",
        )
    ]
