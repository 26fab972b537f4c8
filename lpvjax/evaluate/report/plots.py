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
from .panels import dodged, mdf_marks, style_of  # noqa: E402

__all__ = [
    "plot_detection_vs_magnitude",
    "plot_delay_distributions",
    "plot_confusion",
    "plot_roc",
    "plot_far_calibration",
    "plot_tracking_errors",
    "save_figure",
    "plain_tick",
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
    # the IMU's channels a fault can target (lpvjax.sim.faults.IMU_TARGETS)
    "imu.ax": "m/s²",
    "imu.ay": "m/s²",
    "imu.az": "m/s²",
    "imu.gx": "rad/s",
    "imu.gy": "rad/s",
    "imu.gz": "rad/s",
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


def plain_tick(v: float, _pos: Any = None) -> str:
    """A tick label as a plain number (``0.01``, not ``10^-2``); a module-level function, so that a figure
    with it pickles and is drawn by a render worker."""
    return f"{v:g}"


def _minor_tick(v: float, _pos: Any = None) -> str:
    """Minor log ticks labelled at 2 and 5 of each decade only."""
    return f"{v:g}" if f"{v:.1g}"[0] in "25" else ""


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


#: Height (rate units) of one row of notes above a detection-rate panel's rates (which end at 1.02): the panel's
#: notes and the "n/a" labels sit there, where no rate can be drawn.
HEAD_ROW = 0.09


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
    styles: Mapping[str, Mapping] | None = None,
    mdf: Sequence[tuple[str, Mapping]] = (),
    mdf_who: str = "",
    note_names: Mapping[str, str] | None = None,
    legend: bool = True,
) -> list:
    """Detection rate vs |magnitude| with its confidence band, one curve per ``group`` value.

    A cell with fewer than ``min_n`` flights behind the rate (``n``; default: fewer than 1) is *not drawn as
    a rate*: the line breaks there and a grey dotted column, labelled "n/a" above the rates, marks the
    magnitude; its flights are accounted for in ``diverged_ax`` (the cells' ``diverged_rate`` with its band),
    where divergence is a result in its own right and never reads as a detection rate of 0.  A curve with no
    cell to draw is named in a note above the rates.

    Every curve is moved sideways by its style's ``dx`` (points; by default the curves are spread
    :data:`~lpvjax.evaluate.report.panels.DODGE_PT` apart), so that curves through the same points (one
    magnitude, every detector at rate 1) stay visible side by side.  The notes (minimum detectable fault,
    curves not drawn) and the "n/a" labels go in rows above the rates (the axis runs past 1), where no data
    point is.  The legend goes outside the axes, on the right (``legend=False``: none, for a figure legend).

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
        The group value (or values: a list, tuple or set) drawn above the others (the scheme against the
        baselines).
    styles : mapping, optional
        Style per curve label (``color``, ``marker``, ``ls``, ``mfc``, ``dx``;
        :func:`lpvjax.evaluate.report.panels.curve_styles`): the same label looks the same in every panel.
    mdf : sequence of (str, mapping)
        Minimum detectable faults to mark (``(sign text, mdf.csv row)``), in the colour of ``front``:
        :func:`lpvjax.evaluate.report.panels.mdf_marks`.
    mdf_who : str
        Whose minimum detectable fault it is (the notes' and legend entries' prefix).
    note_names : mapping, optional
        A shorter name per curve label for the note of the curves not drawn (the legend has the long one).
    legend : bool
        Draw this axes' legend (outside, right).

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
    groups = list(m.groupby(group, sort=True))
    fronts = set(front) if isinstance(front, (set, frozenset, list, tuple)) else {front}
    front_color = None
    for idx, (gval, g) in enumerate(groups):
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        if labels is not None and gval in labels:
            lab = labels[gval]
        else:
            # grouped by fault_sensor, the key is a sensor code (the stub types it as any scalar)
            lab = sensor_label(int(cast(int, gval)), names) if group == "fault_sensor" else str(gval)
        st = style_of(lab, idx, len(groups), styles)
        tr = dodged(ax, st["dx"])
        if gval in fronts:
            front_color = st["color"]
        n = g["n"].to_numpy(float) if "n" in g else np.full(len(g), np.inf)
        shown = n >= need
        dv = div[div[group] == gval]
        if not shown.any():  # nothing to draw: named in a note instead of a curve that is not there
            hidden.append(lab)
            # its lost flights still are a result: drawn in its style, labelled (it has no rate line)
            _diverged(diverged_ax, dv, st, label=lab)
            continue
        val, lo, hi = (np.where(shown, g[c].to_numpy(float), np.nan) for c in ("value", "lo", "hi"))
        (line,) = ax.plot(
            g["_m"],
            val,
            marker=st["marker"],
            ms=4.5 if gval in fronts else 4,
            color=st["color"],
            mfc=st.get("mfc"),
            label=lab,
            ls=st["ls"],
            zorder=3 if gval in fronts else 2,
            transform=tr,
        )
        band = ax.fill_between(g["_m"], lo, hi, color=st["color"], alpha=0.2, lw=0, transform=tr)
        handles.append((line, band))
        na_mags |= set(g["_m"].to_numpy(float)[~shown].tolist())
        _diverged(diverged_ax, dv, st)
    # rows of notes above the rates: the MDF per sign, the curves not drawn, the "n/a" labels (lowest)
    hidden_note = []
    if hidden:
        short = [(note_names or {}).get(h, h) for h in hidden]
        what = "no rate drawn" if len(hidden) == len(groups) else "not drawn: " + "; ".join(short)
        hidden_note = textwrap.wrap(f"{what} (every cell < {need} evaluable flights)", 75)
    rows = len(mdf) + len(hidden_note) + bool(na_mags)
    top = 1.02 + HEAD_ROW * rows + (0.02 if rows else 0.0)
    ax.set_ylim(-0.02, top)
    ax.set_yticks(np.linspace(0.0, 1.0, 6))
    notes = mdf_marks(ax, mdf, unit, front_color or "k", -0.02, 1.02, mdf_who) if mdf else []
    for i, txt in enumerate(notes + hidden_note):
        ax.text(
            0.01, top - 0.01 - i * HEAD_ROW, txt, transform=ax.get_yaxis_transform(), va="top", fontsize=7
        )
    hi_frac = (1.02 + 0.02) / (top + 0.02)  # the dotted n/a columns end where the rates end
    for i, x in enumerate(sorted(na_mags)):
        ax.axvline(
            x,
            0.0,
            hi_frac,
            color="0.6",
            ls=":",
            lw=1.5,
            label=None if i else f"rate not shown: < {need} evaluable flights (pre-alarmed or diverged)",
        )
        ax.text(x, 1.03, "n/a", ha="center", va="bottom", fontsize=7, color="0.35")
    if target is not None:
        handles.append(ax.axhline(target, color="k", ls=":", lw=1, label=f"target {target:g}"))
    xl = f"fault magnitude |m| ({unit})" if unit else "fault magnitude |m|"
    ax.set_ylabel(metric.replace("_", " "))
    ax.grid(alpha=0.3)
    for a in (ax, diverged_ax) if legend else ():  # beside the axes, never over the curves
        if a is not None and a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    if diverged_ax is not None:
        diverged_ax.set_ylim(-0.02, 1.02)
        diverged_ax.set_ylabel("diverged")
        diverged_ax.set_xlabel(xl)
        diverged_ax.grid(alpha=0.3)
    else:
        ax.set_xlabel(xl)
    return handles


def _diverged(ax, d: pd.DataFrame, st: Mapping, label: str | None = None) -> None:
    """The diverged rate of one curve's cells, with its band, on the diverged panel ``ax`` (``None``: none), in
    the curve's style ``st`` (moved sideways as its rates are)."""
    if ax is None or not len(d):
        return
    d = d.assign(_m=d["magnitude"].abs()).sort_values("_m")
    tr = dodged(ax, st["dx"])
    ax.plot(
        d["_m"],
        d["value"],
        marker="s",
        ms=3,
        color=st["color"],
        mfc=st.get("mfc"),
        ls=st["ls"],
        label=label,
        transform=tr,
    )
    ax.fill_between(d["_m"], d["lo"], d["hi"], color=st["color"], alpha=0.15, lw=0, transform=tr)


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
    step: float | None = None,
) -> dict:
    """Detection delays (detected, valid realizations) per ``group`` value: a box where at least
    :data:`BOX_MIN` flights were detected, the flights as points below, each annotated with
    ``detected/evaluable`` (evaluable: valid and not pre-alarmed) along the top, above the data; missed flights
    are censored at the end of the detection window ``censor`` (s after onset, drawn as a dashed line) and are
    not drawn.  A group with nothing to draw keeps its place, labelled with the reason: every flight diverged,
    fewer than ``min_n`` evaluable flights, none detected.

    Delays fall on simulation steps: with ``step`` (s) the delay axis is symmetric-log, linear below one step,
    so that 0 s, one step and ten steps stay apart and the window end fits on the axis.  What the panel says
    about its axis (the window end, every delay 0 s) goes in the x label, where it overlaps no other label.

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
                rotation=90 if r[4] else 0,  # a reason hangs down its own empty column
                bbox=dict(fc="white", ec="none", pad=0.5) if r[4] else None,
            )
    notes = _delay_limits(ax, top, bool(data), censor, step)
    ax.set_ylabel("detection delay (s)" + (f", steps of {step:g} s" if step else ""))
    what = {
        "magnitude": f"fault magnitude m ({unit})" if unit else "fault magnitude m",
        "fault_sensor": "faulty sensor",
    }
    xl = what.get(group, group) + "; top: detected/evaluable flights"
    ax.set_xlabel("\n".join([xl, *notes]), fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    return dict(art) | {
        "groups": groups,
        "counts": counts,
        "points": [rows[i - 1][0] for i, _ in few],
        "notes": {r[0]: r[4] for r in rows if r[4]},
    }


#: Share of a delay panel's height the data may fill: the counts along the top sit above it.
DELAY_FILL = 0.85


def _delay_limits(ax, top: float, any_data: bool, censor: float | None, step: float | None) -> list[str]:
    """The delay axis' scale and range and the censoring line of :func:`plot_delay_distributions`; returns the
    notes on them for the x label."""
    from matplotlib.ticker import FuncFormatter

    notes = []
    has_censor = censor is not None and math.isfinite(censor)
    line = f"dashed: window end, {censor:g} s (misses censored there)" if has_censor else ""
    if step:  # linear below one step: 0 s sits above the axis' bottom, one step and ten steps apart
        ax.set_yscale("symlog", linthresh=step, linscale=0.6)
        ax.yaxis.set_major_formatter(FuncFormatter(plain_tick))
        lo, hi = -0.5 * step, max(top, step)
        if has_censor:
            ax.axhline(cast(float, censor), color="0.4", ls="--", lw=1)
            notes.append(line)
            hi = max(hi, cast(float, censor))
    else:
        hi = top if top > 0 else 1.0
        if has_censor and (top >= 0.6 * cast(float, censor) or not any_data):
            ax.axhline(cast(float, censor), color="0.4", ls="--", lw=1)
            notes.append(line)
            hi = max(top, cast(float, censor))
        elif has_censor:  # the delays sit far below the window end: keep them readable, state the censoring
            notes.append(f"misses censored at the window end, {censor:g} s (off scale)")
        lo = -0.05 * hi if any_data and top == 0 else 0.0  # boxes flat on the axis would read as empty
    if any_data and top == 0:
        notes.append("every detection at the onset sample: delay 0 s")
    t = ax.yaxis.get_transform()  # in the scale's coordinates the data fill DELAY_FILL of the height
    a, b = (float(v) for v in np.ravel(t.transform(np.array([[lo], [hi]]))))
    ax.set_ylim(lo, float(np.ravel(t.inverted().transform(np.array([[a + (b - a) / DELAY_FILL]])))[0]))
    return notes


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
    colors: Mapping[str, Any] | None = None,
) -> list:
    """ROC curves (``fpr``, ``tpr`` columns), one per label, with the chance diagonal and, per label in
    ``op_points``, the tuned operating point ``(fpr, tpr)`` (threshold scale 1) as a black-edged marker.
    ``colors``: colour per label (the same magnitude in the same colour on every panel).  The legend goes
    outside the axes, on the right: the curves fill the corner any inside place would take.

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
        (ln,) = ax.step(c["fpr"], c["tpr"], where="post", label=txt, color=(colors or {}).get(lab))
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
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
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
    legend: bool = True,
) -> dict:
    """One tracked output's error over the post-onset window ``[onset, T]`` vs |fault magnitude|.

    Per faulty sensor (and sign of the magnitude) the median over the valid flights with its
    interquartile band; the fault-free twins over the *same* window ``[onset, T]`` as a grey
    horizontal median and band, so both sides cover the same stretch of flight.  Cells with fewer than
    ``min_n`` valid flights are left out (diverged flights have no tracking error to show).  The faulty sensor
    sets the colour (sensor k: colour Ck of the cycle, on every panel), the sign the line style; the legend goes
    outside the axes, on the right (``legend=False``: none, for a figure legend).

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
        (ln,) = ax.plot(
            r[:, 0], r[:, 1], marker="o", ms=3, ls="--" if neg else "-", label=lab, color=f"C{int(k) % 10}"
        )
        ax.fill_between(r[:, 0], r[:, 2], r[:, 3], color=ln.get_color(), alpha=0.15, lw=0)
        lines[lab] = ln
    from matplotlib.ticker import FuncFormatter

    log_scale(ax, "x")
    log_scale(ax, "y")
    plain = FuncFormatter(plain_tick)
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(FuncFormatter(_minor_tick))
    ax.tick_params(axis="y", which="minor", labelsize=7)
    if len(faulty):
        magnitude_ticks(ax, faulty["magnitude"])
        ax.tick_params(axis="x", labelrotation=45, labelsize=8)
    what = "RMSE" if kind == "rmse" else "peak |error|"
    ax.set_ylabel(f"{output} tracking {what} over [onset, T]" + (f" ({unit})" if unit else ""))
    ax.set_xlabel(f"fault magnitude |m| ({magnitude_unit})")
    ax.grid(alpha=0.3, which="both")
    if legend and (lines or fq):
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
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
