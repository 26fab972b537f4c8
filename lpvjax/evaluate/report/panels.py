"""Pieces shared by the report's multi-panel figures (detection, delay, ROC, tracking).

* :func:`figure_legend`: one legend for the whole figure, below the panels, so that no legend covers a curve;
* :func:`curve_styles`: a colour per series (detector or loop variant) and a marker fill and line style per sign
  of the magnitude, fixed by label for every panel of a figure (a panel missing a curve shifts no colour);
* :func:`dodged`: a horizontal offset in points, so that curves through the same points stay visible;
* :func:`mdf_marks`: the minimum detectable fault of an mdf.csv row drawn on a detection-rate panel.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib import transforms

__all__ = ["figure_legend", "curve_styles", "style_of", "dodged", "DODGE_PT", "mdf_marks", "signed_label"]

#: Horizontal distance (points) between neighbouring dodged curves: a 4.5 pt marker stays clear of the next.
DODGE_PT = 5.5


def figure_legend(fig, axes: Iterable, fontsize: float = 8, ncol: int | None = None, extra: Sequence = ()):
    """One legend of the labelled artists of ``axes`` (each label once, first seen first), below the figure's
    panels: anchored at the figure's bottom edge and hanging under it, where no panel is (``save_figure``'s
    tight bounding box takes it in).  ``extra``: ``(handle, label)`` pairs appended.  Returns the legend, or
    ``None`` when nothing is labelled."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_"):
                seen.setdefault(lab, h)
    for h, lab in extra:
        seen.setdefault(lab, h)
    if not seen:
        return None
    n = len(seen)
    ncol = ncol or min(n, 3 if max(len(s) for s in seen) > 30 else 4)
    return fig.legend(
        list(seen.values()),
        list(seen),
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=fig.transFigure,
        ncol=ncol,
        fontsize=fontsize,
        frameon=False,
    )


def signed_label(series: str, neg: bool, both: bool) -> str:
    """A curve's label: its series, with the sign of its magnitudes when the grid has both signs."""
    return f"{series}, {'m < 0' if neg else 'm > 0'}" if both else series


def curve_styles(series: Sequence[str], both: bool) -> dict[str, dict]:
    """Style per curve label (:func:`signed_label` of each series and sign): colour by the series' place in
    ``sorted(series)`` (the tenth colour onwards changes the marker), m > 0 filled markers on solid lines,
    m < 0 hollow markers on dashed lines.  ``dx`` (points) sets each curve apart horizontally, the same in
    every panel: the m < 0 curves left of the m > 0 ones, a gap between the two signs."""
    out: dict[str, dict] = {}
    order = sorted(series)
    signs = (True, False) if both else (False,)
    n = len(order)
    for si, neg in enumerate(signs):
        for j, s in enumerate(order):
            # places: the signs' groups side by side, one empty place between them
            place = si * (n + 1) + j - (len(signs) * (n + 1) - 2) / 2
            out[signed_label(s, neg, both)] = {
                "color": f"C{j % 10}",
                "marker": ("o", "s", "D")[(j // 10) % 3],
                "ls": "--" if neg else "-",
                "mfc": "white" if neg else None,
                "dx": place * DODGE_PT,
            }
    return out


def style_of(lab: str, idx: int, n: int, styles: Mapping | None) -> dict:
    """The style of curve ``lab`` (``idx`` of ``n`` on its panel): from ``styles`` when it has the label (fixed
    across a figure's panels), else by its place: a colour of the cycle (the line style changes after ten) and
    a dodge that spreads the ``n`` curves :data:`DODGE_PT` apart."""
    if styles is not None and lab in styles:
        return dict(styles[lab])
    return {
        "color": f"C{idx % 10}",
        "marker": "o",
        "ls": ("-", "--", ":")[(idx // 10) % 3],
        "mfc": None,
        "dx": (idx - (n - 1) / 2) * DODGE_PT,
    }


def dodged(ax, dx: float):
    """``ax``'s data transform moved ``dx`` points to the right (``dx == 0``: the data transform itself)."""
    if not dx:
        return ax.transData
    return transforms.offset_copy(ax.transData, fig=ax.figure, x=dx, y=0.0, units="points")


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def mdf_marks(
    ax, rows: Sequence[tuple[str, Mapping]], unit: str, color, y0: float, y1: float, who: str = ""
) -> list[str]:
    """Draw the minimum detectable faults ``rows`` (``(sign text, mdf.csv row)``; sign text ``""`` with one
    sign) on a detection-rate panel whose rates span ``y0``..``y1`` in data coordinates, and return one note
    line per row for the panel: a fitted MDF as a dash-dotted vertical line with its interval as a shaded span,
    a bracket between two grid points as a hatched span, "at or below" / "not reached" / no usable cell as a
    note only.  The line and the span carry legend labels (one entry each for the figure legend), prefixed
    with ``who`` (the detector), as the notes are."""
    notes: dict[str, list[str]] = {}  # note body -> the signs it holds for
    u = f" {unit}" if unit and unit != "relative" else ""
    lo_ax, hi_ax = ax.get_ylim()
    frac = ((y0 - lo_ax) / (hi_ax - lo_ax), (y1 - lo_ax) / (hi_ax - lo_ax))
    name = f"{who} MDF".strip()
    for sign, r in rows:
        st = str(r.get("status", ""))
        lo, hi, top = (float(r.get(c, math.nan)) for c in ("mdf_lo", "mdf_hi", "max_magnitude"))
        if math.isinf(hi) and math.isfinite(top):
            hi = top * 1.25  # the span runs to the axis end (magnitude_ticks' limit)
        if st == "fitted":
            m = float(r["mdf"])
            ax.axvline(m, *frac, color=color, ls="-.", lw=1.2, zorder=1.5, label=f"{name}, fitted")
            body = f"{_fmt(m)}{u}"
            if np.isfinite([lo, hi]).all():
                ax.axvspan(
                    lo, hi, *frac, color=color, alpha=0.12, lw=0, zorder=0.5, label=f"{name}, its interval"
                )
                hi_txt = "beyond the grid" if math.isinf(float(r["mdf_hi"])) else _fmt(float(r["mdf_hi"]))
                body += f" [{_fmt(lo)}, {hi_txt}]"
        elif st == "between grid points":
            ax.axvspan(
                lo,
                hi,
                *frac,
                fc="none",
                ec=color,
                hatch="//",
                lw=0,
                alpha=0.3,
                zorder=0.5,
                label=f"{name} between two grid points",
            )
            body = f"between {lo:g} and {hi:g}{u} (the rate jumps between these grid points)"
        elif st == "below grid":
            body = f"at or below {float(r['min_magnitude']):g}{u}, the smallest magnitude flown"
        elif st in ("above grid", "never detected"):
            body = f"not reached up to {top:g}{u}" if math.isfinite(top) else "not reached"
        else:
            body = "no cell with enough evaluable flights"
        notes.setdefault(body, []).append(sign)
    out = []
    for body, signs in notes.items():
        which = "" if signs == [""] else ("both signs" if len(signs) > 1 else signs[0])
        out.append(f"{name}{' (' + which + ')' if which else ''}: {body}")
    return out
