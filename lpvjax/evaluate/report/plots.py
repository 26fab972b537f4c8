"""Figures of the Monte Carlo evaluation (matplotlib, Agg backend).

Each ``plot_*`` function draws on ``ax`` (a new figure when omitted) and
returns the artists it created so callers and tests can inspect them.
:func:`save_figure` writes each figure atomically, as PNG and in the formats :func:`figure_formats` adds.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import math
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")  # headless: never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ...choices import FaultType, FigureFormat, values
from ...io import atomic_write_bytes  # noqa: E402
from ..decisions.isolation import decision_label  # noqa: E402
from . import render  # noqa: E402

__all__ = [
    "plot_detection_vs_magnitude",
    "plot_delay_distributions",
    "plot_confusion",
    "plot_roc",
    "plot_far_calibration",
    "plot_tracking_errors",
    "save_figure",
    "figure_formats",
    "sensor_label",
    "sensor_unit",
    "magnitude_unit",
    "residual_label",
    "fmt_magnitude",
    "magnitude_ticks",
]

#: Units of the sensors the designs can measure (physical state names, Eq. 1).
UNITS = {
    "x": "m",
    "y": "m",
    "z": "m",
    "u": "m/s",
    "v": "m/s",
    "w": "m/s",
    "psi": "rad",
    "theta": "rad",
    "phi": "rad",
    "p": "rad/s",
    "q": "rad/s",
    "r": "rad/s",
}


def _ax(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    return ax


def log_scale(ax, axis: str = "y") -> bool:
    """Put ``axis`` of ``ax`` on a log scale when a value drawn on it (its lines) is positive; else keep it
    linear (matplotlib would warn that the data "cannot be log-scaled", e.g. stuck faults' magnitude 0 or all
    zero errors).  Returns whether the scale is log."""
    mine = ax.get_yaxis_transform() if axis == "y" else ax.get_xaxis_transform()  # axhline / axvline
    vals = [
        np.asarray(ln.get_ydata() if axis == "y" else ln.get_xdata(), float).ravel()
        for ln in ax.get_lines()
        if ln.get_transform() in (ax.transData, mine)  # drawn in data coordinates on this axis
    ]
    v = np.concatenate(vals) if vals else np.zeros(0)
    if not np.any(v[np.isfinite(v)] > 0):
        return False
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    return True


def sensor_label(k: int, names: Sequence[str] | None = None) -> str:
    """Human label of a sensor index / decision code."""
    return decision_label(k, names)


def sensor_unit(name: str) -> str:
    """Unit of a sensor's reading (``""`` when unknown)."""
    return UNITS.get(str(name), "")


def cell_magnitude(ft: str, m: float, sensor: str) -> str:
    """A cell's magnitude with its unit, ``–`` for a fault without a size (stuck)."""
    if ft in values(FaultType) and not FaultType(ft).has_magnitude:
        return "–"
    return fmt_magnitude(m, magnitude_unit(sensor, ft))


def magnitude_unit(sensor: str, fault_type: str = FaultType.BIAS) -> str:
    """Unit of a fault magnitude on ``sensor``: the sensor's unit (bias, stuck, sinusoid, intermittent),
    unit/s (drift), or ``"relative"`` (gain: the sensor reads (1 + m) y)."""
    u = sensor_unit(sensor)
    if fault_type == FaultType.GAIN:
        return "relative"
    if fault_type == FaultType.DRIFT:
        return f"{u}/s" if u else "1/s"
    return u


def residual_label(k: int, names: Sequence[str]) -> str:
    """Residual ``k`` named by the sensor it excludes: ``r¬x`` (the GOS member without sensor x)."""
    return f"r¬{names[k]}" if 0 <= k < len(names) else f"r¬{k}"


def fmt_magnitude(m: float, unit: str = "", signed: bool = False) -> str:
    """``+0.5 m`` / ``0.5 rad`` (``signed``: always show the sign)."""
    txt = f"{m:+g}" if signed else f"{m:g}"
    return f"{txt} {unit}".strip() if unit and unit != "relative" else txt


def magnitude_ticks(ax, mags) -> None:
    """Ticks of a log magnitude axis at the grid's magnitudes, written as plain numbers."""
    from matplotlib.ticker import FixedLocator, NullLocator

    mags = sorted({float(abs(m)) for m in mags if abs(m) > 0})
    if not mags:  # no magnitude (stuck faults): one labelled tick on a linear axis
        ax.set_xticks([0.0])
        ax.set_xticklabels(["(none)"])
        ax.set_xlim(-1.0, 1.0)
        return
    ax.xaxis.set_major_locator(FixedLocator(mags))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xticklabels([f"{m:g}" for m in mags])
    ax.set_xlim(mags[0] / 1.25, mags[-1] * 1.25)


def plot_detection_vs_magnitude(
    metrics: pd.DataFrame,
    ax=None,
    group: str = "fault_sensor",
    names: Sequence[str] | None = None,
    metric: str = "detection_rate",
    target: float | None = None,
    min_n: int | None = None,
    unit: str = "",
    diverged_ax=None,
    labels: Mapping | None = None,
    front: Any = None,
) -> list:
    """Detection rate vs |magnitude| with its confidence band, one curve per ``group`` value.

    A cell with fewer than ``min_n`` flights behind the rate (``n``; default: fewer than 1) is *not drawn as
    a rate*: the line breaks there and a grey "n/a" column marks the magnitude; its flights are accounted
    for in ``diverged_ax`` (the cells' ``diverged_rate`` with its band), where divergence is a result in its
    own right and never reads as a detection rate of 0.

    Parameters
    ----------
    metrics : DataFrame
        Tidy cell metrics (``magnitude``, ``group``, ``metric``, ``value``, ``lo``, ``hi``, ``n``),
        typically one fault type.
    ax : Axes, optional
    group : str
        Column that separates curves (sensor by default).
    names : sequence of str, optional
        Sensor names for the legend.
    target : float, optional
        Horizontal line at the detection-rate target.
    min_n : int, optional
        Fewest flights a drawn rate needs.
    unit : str
        Unit of the magnitude axis.
    diverged_ax : Axes, optional
        Where to draw the diverged rate of the same cells.
    labels : mapping, optional
        Legend label per group value.
    front : optional
        The group value drawn above the others (the scheme against the baselines: a single-magnitude panel
        would otherwise hide its point under theirs).

    Returns
    -------
    list
        ``(line, band)`` pairs per curve, then the target line if drawn.
    """
    ax = _ax(ax)
    m = metrics[metrics["metric"] == metric]
    div = metrics[metrics["metric"] == "diverged_rate"]
    handles = []
    na_mags: set[float] = set()
    hidden: list[str] = []
    need = max(1, int(min_n or 1))
    for idx, (gval, g) in enumerate(m.groupby(group, sort=True)):
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        if labels is not None and gval in labels:
            lab = labels[gval]
        else:
            # grouped by fault_sensor, the key is a sensor code (the stub types it as any scalar)
            lab = sensor_label(int(cast(int, gval)), names) if group == "fault_sensor" else str(gval)
        n = g["n"].to_numpy(float) if "n" in g else np.full(len(g), np.inf)
        shown = n >= need
        if not shown.any():  # nothing to draw: named in one legend line instead of a curve that is not there
            hidden.append(lab)
            # its lost flights still are a result: drawn in grey, named in the diverged panel's legend
            _diverged(diverged_ax, div[div[group] == gval], "0.35", "-", label=f"{lab} (no rate drawn)")
            continue
        val, lo, hi = (np.where(shown, g[c].to_numpy(float), np.nan) for c in ("value", "lo", "hi"))
        # beyond the ten colours of the cycle the line style changes, so that no two curves look alike
        (line,) = ax.plot(
            g["_m"],
            val,
            marker="o",
            ms=4 if gval == front else 3,
            label=lab,
            ls=("-", "--", ":")[(idx // 10) % 3],
            zorder=3 if gval == front else 2,
        )
        band = ax.fill_between(g["_m"], lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        handles.append((line, band))
        na_mags |= set(g["_m"].to_numpy(float)[~shown].tolist())
        _diverged(diverged_ax, div[div[group] == gval], line.get_color(), line.get_linestyle())
    for i, x in enumerate(sorted(na_mags)):
        ax.axvline(
            x,
            color="0.6",
            ls=":",
            lw=1.5,
            label=None if i else f"rate not shown: < {need} evaluable flights (pre-alarmed or diverged)",
        )
        ax.text(
            x,
            0.5,
            "n/a",
            rotation=90,
            ha="center",
            va="center",
            fontsize=8,
            color="0.35",
            bbox=dict(fc="white", ec="none", pad=1),
        )
    if target is not None:
        handles.append(ax.axhline(target, color="k", ls=":", lw=1, label=f"target {target:g}"))
    if hidden:
        ax.plot(
            [],
            [],
            " ",
            label=textwrap.fill("not drawn, no cell with enough evaluable flights: " + "; ".join(hidden), 60),
        )
    xl = f"fault magnitude |m| ({unit})" if unit else "fault magnitude |m|"
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if len(handles) + bool(hidden) > 6:  # a long legend goes beside the axes, not over the curves
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.legend(fontsize=7, loc="best")
    if diverged_ax is not None:
        diverged_ax.set_ylim(-0.02, 1.02)
        diverged_ax.set_ylabel("diverged")
        diverged_ax.set_xlabel(xl)
        diverged_ax.grid(alpha=0.3)
    else:
        ax.set_xlabel(xl)
    return handles


def _diverged(ax, d: pd.DataFrame, color, ls, label: str | None = None) -> None:
    """The diverged rate of one curve's cells, with its band, on the diverged panel ``ax`` (``None``: none)."""
    if ax is None or not len(d):
        return
    d = d.assign(_m=d["magnitude"].abs()).sort_values("_m")
    ax.plot(d["_m"], d["value"], marker="s", ms=3, color=color, ls=ls, label=label)
    if label is not None:
        ax.legend(fontsize=6, loc="center left")
    ax.fill_between(d["_m"], d["lo"], d["hi"], color=color, alpha=0.15, lw=0)


#: Below this many detected flights a group's delays are drawn as points, not as a box (a box of 3-6 flights
#: reads as a distribution it is not).
BOX_MIN = 10


def _delay_groups(decided: pd.DataFrame, group: str, min_n: int | None) -> list[tuple]:
    """``(value, delays or None, detected, evaluable, note)`` per ``group`` value of the faulty flights; a group
    with no delay to draw has a note saying why (every flight diverged, too few evaluable, none detected)."""
    faulty = decided[decided["fault_sensor"] >= 0]
    out = []
    for gval, g in faulty.groupby(group, sort=True):
        ok = g["status"].to_numpy() == "ok"
        ev = ok & ~(g["pre_alarmed"].to_numpy(bool) if "pre_alarmed" in g else np.zeros(len(g), bool))
        d = g.loc[ev & g["detected"].to_numpy(bool), "detection_delay"].to_numpy(float)
        d = d[np.isfinite(d)]
        ndiv = int(np.sum(g["status"].to_numpy() == "diverged"))
        if not ok.any():
            note = "all diverged" if ndiv == len(g) else f"no valid flight ({ndiv}/{len(g)} diverged)"
        elif min_n and ev.sum() < min_n:
            note = f"n/a: {int(ev.sum())} evaluable" + (f", {ndiv} diverged" if ndiv else "")
        elif not d.size:
            note = "none detected"
        else:
            note = ""
        out.append((gval, d if not note else None, int(d.size), int(ev.sum()), note))
    return out


def plot_delay_distributions(
    decided: pd.DataFrame,
    ax=None,
    group: str = "fault_sensor",
    names: Sequence[str] | None = None,
    censor: float | None = None,
    unit: str = "",
    min_n: int | None = None,
) -> dict:
    """Detection delays (detected, valid realizations) per ``group`` value: a box where at least
    :data:`BOX_MIN` flights were detected, the flights as points below, each annotated with
    ``detected/evaluable`` (evaluable: valid and not pre-alarmed); missed flights are censored at the end of
    the detection window ``censor`` (s after onset, drawn as a dashed line) and are not drawn.  A group with
    nothing to draw keeps its place, labelled with the reason: every flight diverged, fewer than ``min_n``
    evaluable flights, none detected.

    Returns
    -------
    dict
        Matplotlib's boxplot artists (of the boxes, in order), plus ``"groups"`` (the group values with
        delays drawn, in order), ``"counts"`` (``(detected, evaluable)`` per such group), ``"points"`` (the
        groups drawn as points) and ``"notes"`` (group value -> the reason nothing is drawn).
    """
    ax = _ax(ax)
    rows = _delay_groups(decided, group, min_n)
    groups = [r[0] for r in rows if r[1] is not None]
    counts = [(r[2], r[3]) for r in rows if r[1] is not None]
    data = [r[1] for r in rows if r[1] is not None]
    lab = {"fault_sensor": lambda x: sensor_label(int(x), names), "magnitude": lambda x: f"{x:g}"}.get(
        group, str
    )
    labels = [lab(r[0]) for r in rows]
    pos = [i for i, r in enumerate(rows, 1) if r[1] is not None]
    box = [(i, d) for i, d in zip(pos, data) if d.size >= BOX_MIN]
    art = ax.boxplot([d for _, d in box], positions=[i for i, _ in box], whis=(5, 95)) if box else {}
    few = [(i, d) for i, d in zip(pos, data) if d.size < BOX_MIN]
    for i, d in few:
        ax.plot(np.full(d.size, float(i)), d, "o", ms=4, mfc="none", color="C0")
    top = max((float(np.max(x)) for x in data), default=0.0)
    if rows:
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_xlim(0.5, len(rows) + 0.5)
        for i, r in enumerate(rows, 1):
            ax.annotate(
                r[4] if r[4] else f"{r[2]}/{r[3]}",
                (i, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, -2),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=7,
                rotation=90 if r[4] else 0,
            )
    _delay_limits(ax, top, bool(data), censor)
    ax.set_ylabel("detection delay (s)")
    if group == "magnitude":
        ax.set_xlabel(
            (f"fault magnitude m ({unit})" if unit else "fault magnitude m")
            + "; top: detected/evaluable flights",
            fontsize=9,
        )
    ax.grid(alpha=0.3, axis="y")
    return dict(art) | {
        "groups": groups,
        "counts": counts,
        "points": [rows[i - 1][0] for i, _ in few],
        "notes": {r[0]: r[4] for r in rows if r[4]},
    }


def _delay_limits(ax, top: float, any_data: bool, censor: float | None) -> None:
    """The delay axis' range and the censoring line or note of :func:`plot_delay_distributions`."""
    if censor is not None and math.isfinite(censor):
        if top >= 0.6 * censor or not any_data:
            ax.set_ylim(0, 1.15 * max(top, censor))
            ax.axhline(censor, color="0.4", ls="--", lw=1)
            ax.text(
                0.01,
                censor,
                f" window end {censor:g} s: misses censored here",
                transform=ax.get_yaxis_transform(),
                va="bottom",
                fontsize=7,
                color="0.3",
            )
        else:  # the delays sit far below the window end: keep them readable, state the censoring
            ax.set_ylim(0, 1.2 * top if top > 0 else 1.0)
            ax.text(
                0.01,
                0.90,
                f"misses censored at the window end, {censor:g} s (off scale)",
                transform=ax.transAxes,
                fontsize=7,
                color="0.3",
            )
    elif any_data:
        ax.set_ylim(0, 1.15 * top if top > 0 else 1.0)
    if (
        any_data and top == 0
    ):  # every detection at its onset sample: boxes flat on the axis would read as empty
        ax.set_ylim(-0.05, ax.get_ylim()[1])
        ax.text(
            0.01,
            0.80,
            "every detection at the onset sample: delay 0 s",
            transform=ax.transAxes,
            fontsize=7,
            color="0.3",
        )


def plot_confusion(conf: pd.DataFrame, ax=None, normalize: bool = True, colorbar: bool = True):
    """Confusion matrix (rows: true fault, columns: decision) as an annotated image.

    Parameters
    ----------
    conf : DataFrame
        Wide counts, e.g. :func:`lpvjax.evaluate.decisions.metrics.confusion_wide`.
    normalize : bool
        Colour by row fraction (annotations always show counts).
    colorbar : bool
        Draw a colorbar next to the axes (callers with several panels draw one shared bar instead).

    Returns
    -------
    AxesImage
    """
    ax = _ax(ax)
    c = conf.to_numpy(float)
    tot = c.sum(axis=1, keepdims=True)
    frac = np.divide(c, tot, out=np.zeros_like(c), where=tot > 0) if normalize else c
    im = ax.imshow(frac, cmap="Blues", vmin=0, vmax=1 if normalize else None, aspect="auto")
    for i in range(c.shape[0]):
        for j in range(c.shape[1]):
            ax.text(
                j,
                i,
                f"{int(c[i, j])}",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if frac[i, j] > 0.6 else "black",
            )
    ax.set_xticks(range(c.shape[1]), list(conf.columns), rotation=40, ha="right")
    ax.set_yticks(range(c.shape[0]), list(conf.index))
    ax.set_xlabel("decision")
    ax.set_ylabel("true faulty sensor")
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label="fraction of the row's flights" if normalize else "flights")
    return im


def plot_roc(
    curves: Mapping[str, pd.DataFrame],
    ax=None,
    aucs: Mapping[str, float] | None = None,
    op_points: Mapping[str, tuple[float, float]] | None = None,
    xlabel: str = "P(alarm in [onset, T]) of a fault-free flight",
) -> list:
    """ROC curves (``fpr``, ``tpr`` columns), one per label, with the chance diagonal and, per label in
    ``op_points``, the tuned operating point ``(fpr, tpr)`` (threshold scale 1) as a black-edged marker.

    Returns
    -------
    list of Line2D
        One per curve (the diagonal last).
    """
    ax = _ax(ax)
    lines = []
    marked = False
    for lab, c in curves.items():
        txt = f"{lab} (AUC {aucs[lab]:.3f})" if aucs and lab in aucs else lab
        (ln,) = ax.step(c["fpr"], c["tpr"], where="post", label=txt)
        lines.append(ln)
        if op_points and lab in op_points:
            x, y = op_points[lab]
            ax.plot(
                [x],
                [y],
                "o",
                ms=6,
                color=ln.get_color(),
                mec="k",
                mew=1.2,
                zorder=5,
                clip_on=False,
                label=None if marked else "tuned thresholds (scale 1)",
            )
            marked = True
    # chance, y = x, drawn as a dense polyline so that it stays the diagonal on a non-linear (symlog) x axis
    grid = np.concatenate([[0.0], np.geomspace(1e-6, 1.0, 400)])
    (diag,) = ax.plot(grid, grid, color="0.6", ls=":", lw=1, label="chance (y = x)")
    lines.append(diag)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(alarm in [onset, T]) of a faulty flight")
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=7, loc="best")  # the curves hug the left and the top: best finds the gap
    return lines


def plot_far_calibration(calib: pd.DataFrame, ax=None) -> list:
    """Achieved vs target false-alarm rate with intervals (log–log) and the identity line.

    A point with no false alarm (``far == 0``) cannot sit on a log axis: it is drawn as its upper
    bound with a downward arrow (an upper limit), never at a made-up small value.

    Parameters
    ----------
    calib : DataFrame
        Columns ``target``, ``far``, ``lo``, ``hi`` (optionally ``label``).

    Returns
    -------
    list
        The error-bar container(s) and the identity line.
    """
    ax = _ax(ax)
    out = []
    groups = calib.groupby("label", sort=False) if "label" in calib.columns else [("achieved", calib)]
    for lab, g in groups:
        y = g["far"].to_numpy(float)
        lo, hi = g["lo"].to_numpy(float), g["hi"].to_numpy(float)
        x = g["target"].to_numpy(float)
        zero = ~(y > 0)
        eb = None
        if (~zero).any():
            err = np.vstack([y - lo, hi - y])[:, ~zero]
            eb = ax.errorbar(x[~zero], y[~zero], yerr=err, fmt="o", capsize=3, label=str(lab))
            out.append(eb)
        if zero.any():
            color = eb[0].get_color() if eb is not None else None
            up = ax.errorbar(
                x[zero],
                hi[zero],
                yerr=0.35 * hi[zero],
                uplims=True,
                fmt="_",
                ms=10,
                capsize=0,
                color=color,
                label=None if eb is not None else str(lab),
            )
            out.append(up)
    vals = np.concatenate([calib[c].to_numpy(float) for c in ("target", "lo", "hi", "far")])
    vals = vals[vals > 0]
    lim = [vals.min() / 2, vals.max() * 2]
    (ln,) = ax.plot(lim, lim, "k:", lw=1, label="achieved = target")
    out.append(ln)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("target false-alarm probability per flight")
    ax.set_ylabel("achieved false-alarm rate per flight")
    ax.grid(alpha=0.3, which="both")
    ax.plot([], [], "v", color="0.3", label="arrow: 0 false alarms, upper bound only")
    ax.legend(fontsize=7, loc="upper left")
    return out


def plot_tracking_errors(
    decided: pd.DataFrame,
    output: str,
    ax=None,
    kind: str = "rmse",
    names: Sequence[str] | None = None,
    unit: str = "",
    min_n: int = 1,
    magnitude_unit: str = "sensor units",
) -> dict:
    """One tracked output's error over the post-onset window ``[onset, T]`` vs |fault magnitude|.

    Per faulty sensor (and sign of the magnitude) the median over the valid flights with its
    interquartile band; the fault-free twins over the *same* window ``[onset, T]`` as a grey
    horizontal median and band, so both sides cover the same stretch of flight.  Cells with fewer than
    ``min_n`` valid flights are left out (diverged flights have no tracking error to show).

    Returns
    -------
    dict
        ``"lines"`` (label -> Line2D), ``"free"`` ((median, q25, q75) of the fault-free twins or None).
    """
    ax = _ax(ax)
    v = decided[decided["status"] == "ok"]
    col = f"track_{output}_{kind}_post"
    lines = {}
    free = v[v["fault_sensor"] < 0]
    fv = free[col].to_numpy(float) if col in free else np.array([])
    fv = fv[np.isfinite(fv)]
    fq = None
    if fv.size:
        fq = tuple(float(q) for q in np.quantile(fv, [0.5, 0.25, 0.75]))
        ax.axhspan(fq[1], fq[2], color="0.85", lw=0)
        ax.axhline(fq[0], color="0.4", lw=1.2, label="fault-free (same window)")
    faulty = v[v["fault_sensor"] >= 0]
    for key, g in faulty.groupby([faulty["fault_sensor"], faulty["magnitude"] < 0], sort=True):
        k, neg = cast("tuple[int, bool]", key)  # the stub types group keys as Hashable
        rows = []
        for mag, c in g.groupby(g["magnitude"].abs(), sort=True):
            x = c[col].to_numpy(float)
            x = x[np.isfinite(x)]
            if x.size >= max(1, min_n):
                rows.append((mag, *np.quantile(x, [0.5, 0.25, 0.75])))
        if not rows:
            continue
        r = np.asarray(rows)
        lab = f"fault on {sensor_label(int(k), names)}" + (" (m < 0)" if neg else "")
        (ln,) = ax.plot(r[:, 0], r[:, 1], marker="o", ms=3, ls="--" if neg else "-", label=lab)
        ax.fill_between(r[:, 0], r[:, 2], r[:, 3], color=ln.get_color(), alpha=0.15, lw=0)
        lines[lab] = ln
    from matplotlib.ticker import FuncFormatter

    log_scale(ax, "x")
    log_scale(ax, "y")
    plain = FuncFormatter(lambda y, _: f"{y:g}")
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda y, _: f"{y:g}" if f"{y:.1g}"[0] in "25" else ""))
    ax.tick_params(axis="y", which="minor", labelsize=7)
    if len(faulty):
        magnitude_ticks(ax, faulty["magnitude"])
        ax.tick_params(axis="x", labelrotation=45, labelsize=8)
    what = "RMSE" if kind == "rmse" else "peak |error|"
    ax.set_ylabel(f"{output} tracking {what} over [onset, T]" + (f" ({unit})" if unit else ""))
    ax.set_xlabel(f"fault magnitude |m| ({magnitude_unit})")
    ax.grid(alpha=0.3, which="both")
    if lines or fq:
        ax.legend(fontsize=7)
    return {"lines": lines, "free": fq}


#: The formats :func:`save_figure` writes when none are given: PNG only unless a :func:`figure_formats` block
#: asks for more (drawing a PDF as well costs about as much again as the PNG).
_FORMATS: contextvars.ContextVar[tuple[FigureFormat, ...]] = contextvars.ContextVar(
    "lpvjax_figure_formats", default=(FigureFormat.PNG,)
)


@contextlib.contextmanager
def figure_formats(formats: Sequence[str]) -> Iterator[tuple[FigureFormat, ...]]:
    """Within the block, :func:`save_figure` writes every figure in ``formats`` (PNG is always among them).

    Raises
    ------
    ValueError
        A format not in :class:`lpvjax.choices.FigureFormat`.
    """
    asked = [FigureFormat(str(f).lower()) for f in formats]
    chosen = tuple(dict.fromkeys([FigureFormat.PNG, *asked]))
    token = _FORMATS.set(chosen)
    try:
        yield chosen
    finally:
        _FORMATS.reset(token)


def save_figure(fig, stem: str | Path, formats: Sequence[str] | None = None, dpi: int = 130) -> list[Path]:
    """Save ``fig`` as ``stem.<format>`` for each format, atomically; close it.

    Within a :func:`lpvjax.evaluate.report.render.rendering` block a worker process draws it and the file is
    written when its bytes arrive (at the latest when the block ends).

    Parameters
    ----------
    formats : sequence of str, optional
        Default: the enclosing :func:`figure_formats` block's, else PNG only.

    Returns
    -------
    list of Path
    """
    stem = Path(stem)
    chosen = [str(f) for f in (formats if formats is not None else _FORMATS.get())]
    paths = [stem.with_suffix(f".{fmt}") for fmt in chosen]
    if render.submit(fig, paths, chosen, dpi):  # drawn by a worker, written when it is done
        plt.close(fig)
        return paths
    for fmt, p in zip(chosen, paths, strict=True):
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
        atomic_write_bytes(p, buf.getvalue())
    plt.close(fig)
    return paths
