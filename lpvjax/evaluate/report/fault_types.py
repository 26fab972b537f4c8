"""The report's overview of every fault type: one row per fault type and magnitude, one column per sensor, what
the scheme does with it (detected, isolated, how fast, how many flights were lost), and the baseline detectors'
detection on the same flights -- so that a reader sees at once where the scheme is blind."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from ...choices import Detector, FaultType
from ...sim.faults import FAULT_TYPES
from ..decisions.points import CELL_KEYS
from .common import (
    ReportContext,
    cell_lookup,
    fault_rows,
    key_value,
    md_table,
    select_variant,
    variant_label,
    variants_of,
)

__all__ = ["fault_type_overview"]


def _cell(look: dict, key: tuple) -> dict:
    return look.get(tuple(key_value(x) for x in key), {})


def _pct(r) -> str:
    return f"{100 * r.value:.0f} %"


def _gos_text(cell: dict, need: int) -> str:
    """``det 64/64 · iso 100 % · 0.12 s`` (· ``div 3/64`` when flights were lost), or why there is no rate."""
    tot, div = cell.get("n_total"), cell.get("n_diverged")
    ntot = int(tot.value) if tot is not None else 0
    ndiv = int(div.value) if div is not None and div.value == div.value else 0
    lc = cell.get("lost_control_rate")
    nlc = int(lc.count) if lc is not None and lc.count == lc.count else ndiv
    lost = " · ".join(
        x for x in (f"div {ndiv}/{ntot}" if ndiv else "", f"lost {nlc}/{ntot}" if nlc > ndiv else "") if x
    )
    det = cell.get("detection_rate")
    if det is None or not det.n >= need:
        pre = cell.get("n_pre_alarmed")
        npre = int(pre.value) if pre is not None and pre.value == pre.value else 0
        why = ", ".join(x for x in (lost, f"{npre} pre-alarmed" if npre else "") if x)
        return f"n/a ({why})" if why else "n/a"
    parts = [f"det {int(det.count)}/{int(det.n)}"]
    iso = cell.get("isolation_accuracy")
    if det.count > 0 and iso is not None and iso.n > 0:
        parts.append(f"iso {_pct(iso)}")
    dm = cell.get("delay_median")
    if det.count > 0 and dm is not None and dm.value == dm.value:
        parts.append(f"{dm.value:.2g} s")
    if lost:
        parts.append(lost)
    return " · ".join(parts)


def _baseline_text(look: dict, key: list, k_det: int, detectors: Sequence[str], need: int) -> str:
    out = []
    for d in detectors:
        kk = list(key)
        kk[k_det] = d
        cell = _cell(look, tuple(kk))
        if not cell:  # not flown (a loop that reconfigures: the supervisor isolates with the GOS)
            continue
        det = cell.get("detection_rate")
        if det is not None and det.n >= need:
            out.append(f"{d} {_pct(det)}")
            continue
        pre = cell.get("n_pre_alarmed")
        npre = int(pre.value) if pre is not None and pre.value == pre.value else 0
        out.append(f"{d} n/a" + (f" ({npre} pre-alarmed)" if npre else ""))
    return " · ".join(out) or "–"


def fault_type_overview(ctx: ReportContext, others: pd.DataFrame | None = None) -> list[str]:
    """The section "Every fault type at a glance" (nothing when the sweep has one fault type).

    Parameters
    ----------
    ctx : ReportContext
        Its ``metrics`` (the GOS's tidy cell metrics), ``look`` (cell key -> metric -> row), ``sensors``,
        ``need`` (evaluable flights a cell needs for a rate) and ``varying`` (the variant keys that vary) are read.
    others : DataFrame, optional
        The baseline detectors' cell metrics (same flights).
    """
    _, sensors, metrics, look, need, varying = ctx
    faulty = metrics[(metrics["fault_sensor"] >= 0) & (metrics["metric"] == "n_total")]
    types = [t for t in FAULT_TYPES if t in set(faulty["fault_type"])]
    if len(types) < 2:
        return []
    gos = faulty[faulty["detector"] == Detector.GOS]
    others = others if others is not None and len(others) else None
    baselines = sorted(set(others["detector"]) - {Detector.GOS}) if others is not None else []
    olook = cell_lookup(others) if others is not None else {}
    k_det = CELL_KEYS.index("detector")
    L = [
        "## Every fault type at a glance\n",
        "Per fault type and magnitude (m for x, y, z and rad for psi; drift: m/s and rad/s; gain: relative, the "
        "sensor reads (1 + m) y; a stuck sensor holds its last value and has no magnitude), per sensor: the GOS's detected / evaluable flights "
        "(`det`), correctly isolated share of the detected (`iso`, primary rule), median detection delay after "
        "onset, the flights that diverged (`div`, out of all; they have no decision) and those that lost control "
        "without diverging too (`lost`: diverged or more than 10 m from the reference, out of all; they keep their "
        "decision).  `n/a`: fewer "
        f"than {need} evaluable flights.  "
        + (
            f"Baselines: detection rate of {', '.join(baselines)} on the same flights (same false-alarm target; "
            "`–`: not flown, as in a loop that reconfigures, whose supervisor isolates with the GOS)."
            if baselines
            else ""
        )
        + "\n",
    ]
    rows_of = fault_rows(sensors, gos)
    names = [s for _, s in rows_of]
    for v in variants_of(gos):
        cells = select_variant(gos, v)
        if cells.empty:
            continue
        if varying:
            L.append(f"**{variant_label(v, varying)}**:\n")
        rows = []
        for ft in types:
            c_ft = cells[cells["fault_type"] == ft]
            mags = sorted(set(c_ft["magnitude"]), key=lambda m: (abs(m), m))
            for m in mags:
                row = {
                    "fault": ft,
                    "magnitude": "–"
                    if ft == FaultType.STUCK
                    else f"{m:+g}"
                    if ft == FaultType.GAIN
                    else f"{m:g}",
                }
                for k, s in rows_of:
                    hit = c_ft[(c_ft["fault_sensor"] == k) & (c_ft["magnitude"] == m)]
                    if hit.empty:
                        row[s] = "–"
                        continue
                    key = [hit.iloc[0][c] for c in CELL_KEYS]
                    row[s] = _gos_text(_cell(look, tuple(key)), need)
                    if baselines:
                        row[f"{s}: baselines"] = _baseline_text(olook, key, k_det, baselines, need)
                rows.append(row)
        if rows:
            df = pd.DataFrame(rows)
            order = ["fault", "magnitude"] + names + [f"{s}: baselines" for s in names]
            L.append(md_table(df[[c for c in order if c in df.columns]]) + "\n")
    return L
