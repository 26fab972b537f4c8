"""The section "Summary per sensor" of report.md: one row per sensor (and sign, and variant), bias faults, GOS.

Every value is read from the run's own tables -- the minimum detectable fault (``mdf``), the cell metrics
(``ctx.look``: the numbers of the detection, isolation, tracking and false-alarm sections) and the claim
verdicts (``claims``) -- and written with the report's own formatters, so the summary can never disagree with
the sections it summarizes.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from ...choices import FaultType
from ...sim.faults import IMU_TARGETS, target_name
from ..decisions.metrics import LOSS_OF_CONTROL
from ..decisions.points import CELL_KEYS
from .common import (
    VARIANT,
    ReportContext,
    cell_key,
    ci_text,
    fault_rows,
    key_value,
    md_table,
    mdf_text,
    select_variant,
)
from .common import variant_label as _variant_label
from .headline import cell_counts, rate_text
from .plots import fmt_magnitude, magnitude_unit

__all__ = ["SECTION", "sensor_summary", "summary_magnitude"]

#: The heading of the section (report.html shows it first).
SECTION = "Summary per sensor"

#: A claim verdict (:func:`lpvjax.evaluate.decisions.metrics.claims`) as the summary reads it.
_CLAIM = {
    "supported": "met",
    "refuted": "not met",
    "too few realizations": "undecided",
    "too few valid flights": "n/a (too few valid flights)",
    "no claim": "no target (fixed thresholds)",
}
#: A held-out validation verdict (:func:`lpvjax.evaluate.decisions.thresholds.far_verdict`) as the summary reads it.
_VALIDATION = {"pass": "met", "fail": "not met", "inconclusive": "undecided", "undersized": "undecided"}
#: The columns of the table, in order (``detection`` and ``FAR`` are named by their targets).
_COLUMNS = [
    "variant",
    "sensor",
    "minimum detectable bias",
    "at",
    "median delay (s)",
    "isolation (correct / detected)",
    "false alarms per flight",
    "tracking cost (Δ RMSE)",
    "lost control",
    "detection",
    "FAR",
]


def summary_magnitude(r: Any, mags: list[float]) -> float | None:
    """The smallest of the grid magnitudes ``mags`` (absolute values) at or above the minimum detectable fault of
    the MDF row ``r``; ``None`` when the MDF is not reached on the grid or has no usable cells.

    A fitted MDF is compared by its estimate; an MDF "between grid points" lies at or below the upper of the two
    points and one "below grid" at or below the smallest magnitude, so those points are taken."""
    status = r["status"]
    if status == "fitted":
        m = float(r["mdf"])
    elif status == "between grid points":
        m = float(r["mdf_hi"])
    elif status == "below grid":
        m = float(r["min_magnitude"])
    else:
        return None
    above = sorted(a for a in mags if a >= m * (1 - 1e-9))
    return above[0] if above else None


def sensor_summary(ctx: ReportContext, mdf: pd.DataFrame, claims: pd.DataFrame) -> list[str]:
    """The section "Summary per sensor": per sensor (and sign of the bias, and loop variant where they vary) the
    minimum detectable bias, and at the smallest grid bias at or above it the median detection delay, the
    isolation share (correct / detected), the tracking cost and the loss-of-control share; the sweep's
    fault-free false alarms per flight; and whether the spec's detection and false-alarm targets are met."""
    run, sensors, metrics, look, need, varying = ctx
    spec = run.spec
    level = f"{spec.level:.0%}"
    det = metrics[
        (metrics["metric"] == "detection_rate")
        & (metrics["fault_sensor"] >= 0)
        & (metrics["fault_type"] == FaultType.BIAS)
    ]
    far_target = getattr(spec, "far", None) if getattr(spec, "threshold_file", None) is None else None
    rows = []
    for v in _variants(metrics):
        far_text, far_verdict = _false_alarms(ctx, claims, v, far_target)
        for k, s in fault_rows(sensors, det):
            cells = select_variant(det[det["fault_sensor"] == k], v)
            signs = sorted({-1 if m < 0 else 1 for m in cells["magnitude"]})  # m < 0 first, as mdf.csv
            if not signs:
                row = {"sensor": s, "minimum detectable bias": f"n/a (no bias fault on {s} in this sweep)"}
                rows.append(_row(v, varying, row, far_text, far_verdict))
                continue
            for sign in signs:
                side = cells[(cells["magnitude"] < 0) == (sign < 0)]
                label = s if len(signs) == 1 else f"{s} ({'m < 0' if sign < 0 else 'm > 0'})"
                row = {"sensor": label} | _sensor_row(ctx, mdf, claims, v, k, sign, side)
                rows.append(_row(v, varying, row, far_text, far_verdict))
    if not rows:  # no faulty cell at all: nothing to summarize
        return []
    det_col = f"detection ≥ {spec.detection_target:g}"
    far_col = f"FAR ≤ {100 * far_target:g} %" if far_target is not None else "FAR target"
    table = pd.DataFrame(rows)
    table = table.reindex(columns=[c for c in _COLUMNS if c in table.columns]).fillna("–")
    table = table.rename(columns={"detection": det_col, "FAR": far_col})
    return [
        f"## {SECTION}\n",
        f"Bias faults, GOS; {level} intervals; the spec's targets: detection ≥ {spec.detection_target:g}"
        + (f", false alarms ≤ {100 * far_target:g} % per flight" if far_target is not None else "")
        + ".\n",
        md_table(table) + "\n",
        f"Minimum detectable bias: detected with probability ≥ {spec.detection_target:g} (section Minimum "
        "detectable fault). The next columns are read at the smallest grid bias at or above it (`at`; n/a, with "
        "the reason, where that cell has too few evaluable flights): the median detection delay after onset "
        "(delays fall on the simulation step; 0: the alarm came at the onset's own sample); "
        "isolation, correctly isolated / detected flights (primary rule, section Isolation); the tracking cost, "
        "the change of the faulty sensor's own tracked output's RMSE from before to after onset (section "
        f"Tracking); the flights that lost control (diverged or more than {LOSS_OF_CONTROL:g} m off), with the "
        "sensor's worst bias cell. False alarms per flight: the sweep's fault-free flights (the same for every "
        f"sensor). `{det_col}`: the claim at `at` (section Claims and sample size: met = the one-sided {level} "
        "lower bound reaches the target, not met = the upper bound falls short of it, undecided = neither). "
        f"`{far_col}`: the same reading of the sweep's fault-free flights, and of the thresholds' held-out "
        "validation (section Thresholds).\n",
    ]


def _variants(metrics: pd.DataFrame) -> list[dict]:
    """The loop variants (:data:`VARIANT` keys) of the bias cells, in order; the first variant of every faulty
    cell when the sweep has no bias cells (its rows then say so)."""
    faulty = metrics[metrics["fault_sensor"] >= 0]
    bias = faulty[faulty["fault_type"] == FaultType.BIAS]
    var = (bias if len(bias) else faulty)[VARIANT].drop_duplicates()
    out = [dict(zip(VARIANT, r)) for r in var.itertuples(index=False)]
    return out if len(bias) else out[:1]


def _row(v: dict, varying: list[str], row: dict, far_text: str, far_verdict: str) -> dict:
    lead = {"variant": _variant_label(v, varying)} if varying else {}
    return lead | row | {"false alarms per flight": far_text, "FAR": far_verdict}


def _why(cell: dict) -> str:
    """Why a cell has no rate: its diverged and pre-alarmed flights (as the key results say it)."""
    cc = cell_counts(cell)
    why = f"{cc['n_diverged']}/{cc['n_total']} diverged"
    return why + (f", {cc['n_pre_alarmed']} pre-alarmed" if cc["n_pre_alarmed"] else "")


def _sensor_row(
    ctx: ReportContext,
    mdf: pd.DataFrame,
    claims: pd.DataFrame,
    v: dict,
    k: int,
    sign: int,
    cells: pd.DataFrame,
) -> dict:
    """The values of one sensor and sign (``cells``: its bias cells' detection-rate rows, variant ``v``)."""
    run, sensors, metrics, look, need, varying = ctx
    s = target_name(k, sensors)
    unit = magnitude_unit(s, FaultType.BIAS)
    out: dict = {}
    m = mdf[(mdf["fault_type"] == FaultType.BIAS) & (mdf["fault_sensor"] == k)] if len(mdf) else mdf
    if len(m):
        m = select_variant(m[(m["sign"] < 0) == (sign < 0)], v)
        if "detector" in m:
            m = m[m["detector"] == "gos"]
    if not len(m):
        return out | {"minimum detectable bias": "n/a (no MDF row)"}
    r = m.iloc[0]
    out["minimum detectable bias"] = mdf_text(r, unit)
    at = summary_magnitude(r, sorted({abs(float(x)) for x in cells["magnitude"]}))
    if at is None:
        why = "not reached on the grid" if r["status"] == "above grid" else str(r["status"])
        return (
            out
            | {
                "at": f"n/a ({why})",
                "detection": "not met on the grid" if r["status"] == "above grid" else f"n/a ({why})",
            }
            | _lost(look, cells, None, unit)
        )
    c = cells[cells["magnitude"].abs() == at].iloc[0]
    cell = look[cell_key(c)]
    ok = c["n"] >= need
    out["at"] = fmt_magnitude(c["magnitude"], unit)
    dm, iso = cell.get("delay_median"), cell.get("isolation_accuracy")
    if not ok:
        na = f"n/a ({int(c['n'])} evaluable: {_why(cell)})"
        out["median delay (s)"] = na
        out["isolation (correct / detected)"] = na
    else:
        out["median delay (s)"] = ci_text(dm.value, dm.lo, dm.hi, pct=False) if dm is not None else "–"
        out["isolation (correct / detected)"] = (
            f"{int(iso.count)}/{int(iso.n)} = {rate_text(cell, 'isolation_accuracy')}"
            if iso is not None and iso.n > 0
            else "– (none detected)"
        )
    dev = cell.get(f"track_{s}_rmse_dev")
    if dev is None:
        why = (
            "an IMU channel is no tracked output: section Tracking"
            if s in IMU_TARGETS
            else f"{s} not tracked"
        )
        out["tracking cost (Δ RMSE)"] = f"n/a ({why})"
    elif dev.value != dev.value:
        out["tracking cost (Δ RMSE)"] = "n/a (no valid flight)"
    else:
        out["tracking cost (Δ RMSE)"] = _with_unit(ci_text(dev.value, dev.lo, dev.hi, pct=False), unit)
    out |= _lost(look, cells, c, unit)
    out["detection"] = _claim_verdict(claims, c)
    return out


def _with_unit(text: str, unit: str) -> str:
    """``"0.075 [0.073, 0.076]"`` as ``"0.075 m [0.073, 0.076]"``: the unit after the estimate, as an MDF."""
    if not unit or text == "–":
        return text
    head, _, tail = text.partition(" ")
    return f"{head} {unit}" + (f" {tail}" if tail else "")


def _lost(look: dict, cells: pd.DataFrame, c: Any, unit: str) -> dict:
    """The loss-of-control share of the cell ``c`` (none: only the worst of ``cells``), and the sensor's worst
    bias cell (``cells``) where it lost more."""
    worst, wc = None, -1.0
    for _, x in cells.iterrows():
        lc = look[cell_key(x)].get("lost_control_rate")
        if lc is not None and lc.n > 0 and lc.value > wc:
            worst, wc = (x, lc), float(lc.value)

    def text(lc) -> str:
        return f"{int(lc.count)}/{int(lc.n)} = {100 * lc.value:.1f} %"

    if c is None:
        if worst is None:
            return {}
        x, lc = worst
        return {
            "lost control": f"worst {text(lc)} at {fmt_magnitude(x['magnitude'], unit)}"
            if lc.count
            else "none"
        }
    lc = look[cell_key(c)].get("lost_control_rate")
    here = text(lc) if lc is not None and lc.n > 0 else "–"
    if worst is not None and lc is not None and worst[1].value > lc.value:
        x, wl = worst
        here += f" (worst {int(wl.count)}/{int(wl.n)} at {fmt_magnitude(x['magnitude'], unit)})"
    return {"lost control": here}


def _claim_verdict(claims: pd.DataFrame, c: Any) -> str:
    """The claim verdict of the cell of the metrics row ``c`` in the summary's words (``"–"``: no claim row)."""
    if not len(claims):
        return "–"
    key = cell_key(c)
    sel = pd.Series(True, index=claims.index)
    for col, val in zip(CELL_KEYS, key):
        if col in claims:
            sel &= claims[col].map(key_value) == val
    hit = claims[sel]
    if "detector" in hit:
        hit = hit[hit["detector"] == "gos"]
    return _CLAIM.get(str(hit["verdict"].iloc[0]), str(hit["verdict"].iloc[0])) if len(hit) else "–"


def _false_alarms(
    ctx: ReportContext, claims: pd.DataFrame, v: dict, far_target: float | None
) -> tuple[str, str]:
    """The sweep's fault-free false alarms per flight of variant ``v`` (as the key results write them) and the
    verdict against the spec's target: on those flights (the claim), then on the held-out flights of the
    thresholds' validation."""
    metrics = ctx.metrics
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    r = select_variant(fa, v)
    if not len(r):  # the fault-free twins at another onset are the same flights (common seeds)
        r = select_variant(fa, v, [x for x in VARIANT if x != "onset"])
    if not len(r):
        return "n/a (no fault-free flights)", "–"
    r = r.iloc[0]
    text = f"{int(r['count'])}/{int(r['n'])} = {ci_text(r['value'], r['lo'], r['hi'])}"
    if far_target is None:
        return text, _CLAIM["no claim"]
    verdict = f"sweep: {_claim_verdict(claims, r)}"
    val = _validation(ctx.run.thresholds, v)
    if val and float(v["threshold_scale"]) == 1.0:  # the held-out flights are flown at the tuned thresholds
        verdict += (
            f"; held-out {val['false_alarms']}/{val['n']}: {_VALIDATION.get(val['verdict'], val['verdict'])}"
        )
    return text, verdict


def _validation(thresholds: dict, v: dict) -> dict | None:
    """The held-out validation of the GOS thresholds of variant ``v`` (keyed ``design|p<persistence>[|variant]``
    by the sweep), ``None`` when it has none."""
    for key, th in thresholds.items():
        parts = str(key).split("|")
        if th.get("detector", "gos") != "gos" or len(parts) < 2:
            continue
        variant = parts[2] if len(parts) > 2 else "default"
        persistence = v["persistence"]
        same_p = isinstance(persistence, (int, float)) and not math.isnan(float(persistence))
        if (
            parts[0] == str(v["design"])
            and same_p
            and parts[1] == f"p{int(persistence)}"
            and variant == str(v["variant"])
        ):
            val = th.get("validation")
            return val if isinstance(val, dict) and "verdict" in val else None
    return None
