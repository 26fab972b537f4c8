"""Figures of the Monte Carlo evaluation (matplotlib, Agg backend).

Each ``plot_*`` function draws on ``ax`` (a new figure when omitted) and
returns the artists it created so callers and tests can inspect them.
:func:`save_figure` writes PNG and PDF atomically.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # headless: never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..io import atomic_write_bytes  # noqa: E402
from .metrics import flight_tracking  # noqa: E402

__all__ = ["plot_detection_vs_magnitude", "plot_delay_distributions", "plot_confusion", "plot_roc",
           "plot_far_calibration", "plot_tracking_errors", "save_figure", "sensor_label"]


def _ax(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    return ax


def sensor_label(k: int, names: Sequence[str] | None = None) -> str:
    """Human label of a sensor index / decision code."""
    if k == -1:
        return "none"
    if k == -2:
        return "unknown"
    return f"{names[k]}" if names is not None and 0 <= k < len(names) else f"sensor {k}"


def plot_detection_vs_magnitude(
    metrics: pd.DataFrame,
    ax=None,
    group: str = "fault_sensor",
    names: Sequence[str] | None = None,
    metric: str = "detection_rate",
    target: float | None = None,
    min_n: int | None = None,
) -> list:
    """Detection rate vs |magnitude| with its confidence band, one curve per ``group`` value.

    Cells with no valid realization (``n == 0``: all diverged or non-finite) break the line and
    the band and are marked with a red ``x`` at 0; with ``min_n``, cells with ``0 < n < min_n``
    valid realizations get an open marker (too few to trust).

    Parameters
    ----------
    metrics : DataFrame
        Tidy cell metrics (``magnitude``, ``group``, ``metric``, ``value``, ``lo``, ``hi``),
        typically one fault type.
    ax : Axes, optional
    group : str
        Column that separates curves (sensor by default).
    names : sequence of str, optional
        Sensor names for the legend.
    target : float, optional
        Horizontal line at the detection-rate target.

    Returns
    -------
    list
        ``(line, band)`` pairs per curve, then the target line if drawn.
    """
    ax = _ax(ax)
    m = metrics[metrics["metric"] == metric]
    handles = []
    marked_empty = marked_few = False
    for gval, g in m.groupby(group, sort=True):
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        lab = sensor_label(int(gval), names) if group == "fault_sensor" else str(gval)
        n = g["n"].to_numpy(float) if "n" in g else np.full(len(g), np.inf)
        empty = ~(n > 0)
        val, lo, hi = (np.where(empty, np.nan, g[c].to_numpy(float)) for c in ("value", "lo", "hi"))
        (line,) = ax.plot(g["_m"], val, marker="o", ms=3, label=lab)
        band = ax.fill_between(g["_m"], lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        handles.append((line, band))
        if empty.any():
            ax.plot(g["_m"].to_numpy(float)[empty], np.zeros(empty.sum()), "x", color="r", ms=7, mew=1.5,
                    label=None if marked_empty else "no valid realization (diverged)")
            marked_empty = True
        few = (~empty) & (n < min_n) if min_n else np.zeros(len(g), bool)
        if few.any():
            ax.plot(g["_m"].to_numpy(float)[few], val[few], "o", ms=7, mfc="none", color=line.get_color(),
                    label=None if marked_few else f"< {min_n} valid realizations")
            marked_few = True
    if target is not None:
        handles.append(ax.axhline(target, color="k", ls=":", lw=1, label=f"target {target:g}"))
    ax.set_xlabel("fault magnitude |m|")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return handles


def plot_delay_distributions(
    decided: pd.DataFrame, ax=None, group: str = "fault_sensor", names: Sequence[str] | None = None
) -> dict:
    """Box plots of detection delays (detected, valid realizations) per ``group`` value.

    Returns
    -------
    dict
        Matplotlib's boxplot artists, plus ``"groups"`` (the group values in order).
    """
    ax = _ax(ax)
    v = decided[(decided["status"] == "ok") & decided["detected"] & (decided["fault_sensor"] >= 0)]
    groups, data = [], []
    for gval, g in v.groupby(group, sort=True):
        d = g["detection_delay"].to_numpy(float)
        d = d[np.isfinite(d)]
        if d.size:
            groups.append(gval)
            data.append(d)
    labels = [sensor_label(int(x), names) if group == "fault_sensor" else str(x) for x in groups]
    art = ax.boxplot(data, showfliers=True, whis=(5, 95)) if data else {}
    if data:
        ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_ylabel("detection delay (s)")
    ax.grid(alpha=0.3, axis="y")
    return dict(art) | {"groups": groups}


def plot_confusion(conf: pd.DataFrame, ax=None, normalize: bool = True):
    """Confusion matrix (rows: true fault, columns: decision) as an annotated image.

    Parameters
    ----------
    conf : DataFrame
        Wide counts, e.g. :func:`lpvjax.evaluate.metrics.confusion_wide`.
    normalize : bool
        Colour by row fraction (annotations always show counts).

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
            ax.text(j, i, f"{int(c[i, j])}", ha="center", va="center", fontsize=8,
                    color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xticks(range(c.shape[1]), list(conf.columns), rotation=30)
    ax.set_yticks(range(c.shape[0]), list(conf.index))
    ax.set_xlabel("decision")
    ax.set_ylabel("true fault")
    return im


def plot_roc(curves: Mapping[str, pd.DataFrame], ax=None, aucs: Mapping[str, float] | None = None) -> list:
    """ROC curves (``fpr``, ``tpr`` columns), one per label, with the chance diagonal.

    Returns
    -------
    list of Line2D
        One per curve (the diagonal last).
    """
    ax = _ax(ax)
    lines = []
    for lab, c in curves.items():
        txt = f"{lab} (AUC {aucs[lab]:.3f})" if aucs and lab in aucs else lab
        (ln,) = ax.step(c["fpr"], c["tpr"], where="post", label=txt)
        lines.append(ln)
    (diag,) = ax.plot([0, 1], [0, 1], color="0.6", ls=":", lw=1)
    lines.append(diag)
    ax.set_xlabel("false-alarm probability per flight")
    ax.set_ylabel("detection probability")
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=7, loc="lower right")
    return lines


def plot_far_calibration(calib: pd.DataFrame, ax=None) -> list:
    """Achieved vs target false-alarm rate with intervals (log–log) and the identity line.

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
        err = np.vstack([y - g["lo"].to_numpy(float), g["hi"].to_numpy(float) - y])
        out.append(ax.errorbar(g["target"], np.maximum(y, 1e-5), yerr=err, fmt="o", capsize=3, label=str(lab)))
    vals = np.concatenate([calib[c].to_numpy(float) for c in ("target", "lo", "hi")])
    vals = vals[vals > 0]
    lim = [vals.min() / 2, vals.max() * 2]
    (ln,) = ax.plot(lim, lim, "k:", lw=1, label="target = achieved")
    out.append(ln)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("target false-alarm probability per flight")
    ax.set_ylabel("achieved (held-out)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return out


def plot_tracking_errors(
    decided: pd.DataFrame, output: str, ax=None, kind: str = "rmse", group: str = "fault_sensor",
    names: Sequence[str] | None = None,
) -> dict:
    """Distribution of one tracked output's error: fault-free vs each faulty group.

    Uses the post-onset window for faulty realizations and the whole
    evaluated flight for fault-free ones (as :func:`lpvjax.evaluate.metrics.cell_metrics`).

    Returns
    -------
    dict
        Boxplot artists plus ``"groups"``.
    """
    ax = _ax(ax)
    v = decided[decided["status"] == "ok"]
    post = f"track_{output}_{kind}_post"
    groups, data = [], []
    for gval, g in v.groupby(group, sort=True):
        if (g["fault_sensor"] < 0).all():
            x = flight_tracking(g, output, kind)  # a fault-free twin split at an onset: pre + post combined
        else:
            x = g[post].to_numpy(float)
        x = x[np.isfinite(x)]
        if x.size:
            groups.append(gval)
            data.append(x)
    labels = [("fault-free" if int(x) < 0 else sensor_label(int(x), names)) if group == "fault_sensor" else str(x)
              for x in groups]
    art = ax.boxplot(data, whis=(5, 95)) if data else {}
    if data:
        ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_ylabel(f"{output} tracking {kind}")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    return dict(art) | {"groups": groups}


def save_figure(fig, stem: str | Path, formats: Sequence[str] = ("png", "pdf"), dpi: int = 130) -> list[Path]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` atomically; close it.

    Returns
    -------
    list of Path
    """
    stem = Path(stem)
    paths = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
        p = stem.with_suffix(f".{fmt}")
        atomic_write_bytes(p, buf.getvalue())
        paths.append(p)
    plt.close(fig)
    return paths
