"""The head and the verdicts of report.md: the key results (with the flags a reader needs: a false-alarm rate
outside its target, a poor MDF fit) and the claims table."""

from __future__ import annotations

from collections import Counter
from typing import cast

import pandas as pd

from ...choices import FaultType
from ...sim.faults import target_name
from ..decisions.isolation import ORACLE_METRIC
from .common import (
    VARIANT,
    ReportContext,
    cell_key,
    ci_text,
    md_table,
    mdf_text,
    select_variant,
    variant_label,
)
from .plots import fmt_magnitude, magnitude_unit, residual_label
from .variants import variant_overview

__all__ = [
    "ORACLE_LABEL",
    "POOR_FIT_P",
    "cell_counts",
    "rate_text",
    "oracle_text",
    "decided_instead",
    "claims_section",
    "key_results",
]

#: How the report names the directional rule anchored at the true onset (not a decision a monitor can take).
ORACLE_LABEL = "onset-anchored (reads the true onset; not a bound)"
#: A goodness-of-fit p-value below this calls the MDF's logistic curve a poor description of its cells.
POOR_FIT_P = 0.05


def cell_counts(cell: dict) -> dict:
    """The flight counts of a cell (its metrics by name, :func:`~.common.cell_lookup`): ``n_total``, ``n_valid``,
    ``n_diverged``, ``n_nonfinite``, ``n_pre_alarmed`` (0 where the cell has none)."""
    g = lambda m: int(cell[m].value) if m in cell and cell[m].value == cell[m].value else 0  # noqa: E731
    return {k: g(k) for k in ("n_total", "n_valid", "n_diverged", "n_nonfinite", "n_pre_alarmed")}


def rate_text(cell: dict, metric: str, need: int | None = None) -> str:
    """The cell's ``metric`` with its interval (:func:`~.common.ci_text`); ``"n/a (k evaluable)"`` when it has
    fewer than ``need`` evaluable flights, ``"–"`` without the metric or flights."""
    r = cell.get(metric)
    if r is None:
        return "–"
    if need is not None and not r.n >= need:
        return f"n/a ({int(r.n)} evaluable)"
    return ci_text(r.value, r.lo, r.hi) if r.n > 0 else "–"


def oracle_text(cell: dict) -> str:
    """``"; oracle ..."``: the directional rule anchored at the true onset, where the cell has it (else ``""``)."""
    r = cell.get(ORACLE_METRIC)
    if r is None or not r.n > 0:
        return ""
    return f"; {ORACLE_LABEL}: correct {rate_text(cell, ORACLE_METRIC)}"


def decided_instead(d: pd.DataFrame, sensors) -> str:
    """The sensors that the detected, mis-isolated flights of ``d`` were isolated to, most frequent first
    (``"y 3, z 1"``; ``"–"`` for none)."""
    v = d[(d["status"] == "ok") & d["detected"].astype(bool)]
    v = v[(v["isolated"] >= 0) & (v["isolated"] != v["fault_sensor"])]
    c = Counter(int(x) for x in v["isolated"])
    return ", ".join(f"{sensors[k]} {n}" for k, n in c.most_common()) or "–"


def _far_flag(spec, r) -> str:
    """A flag for a sweep fault-free false-alarm rate whose interval lies outside the tuning target ('' else)."""
    target = getattr(spec, "far", None) if getattr(spec, "threshold_file", None) is None else None
    if target is None or float(r["threshold_scale"]) != 1.0 or not r["n"] > 0:
        return ""
    if r["lo"] > target:
        return (
            f" — **above the {100 * target:g} % target**: the whole interval lies above it (the tuned "
            "thresholds do not hold their target on these flights)"
        )
    if r["hi"] < target:
        return f" — below the {100 * target:g} % target (the whole interval lies below it)"
    return ""


def _fit_flag(r) -> str:
    """A flag for an MDF whose logistic fit describes its cells poorly (goodness-of-fit p < POOR_FIT_P)."""
    p = r.get("fit_p", float("nan"))
    if r.get("status") != "fitted" or not p < POOR_FIT_P:
        return ""
    return (
        f" — **poor fit** (goodness-of-fit p = {p:.2g} < {POOR_FIT_P:g}: the curve does not describe the "
        "cells; read the detection table)"
    )


def claims_section(spec, sensors, claims, need) -> list[str]:
    """The "Claims and sample size" section: the verdicts' counts and the cells neither supported nor refuted."""
    if not len(claims):
        return []
    L = ["## Claims and sample size\n"]
    nf = claims[claims["fault_sensor"] >= 0]
    ff = claims[claims["fault_sensor"] < 0]
    parts = []
    for label, part in (
        (f"detection rate ≥ {spec.detection_target:g} on the {len(nf)} faulty cells", nf),
        (f"{ff['claim'].iloc[0] if len(ff) else ''} on the {len(ff)} fault-free cells", ff),
    ):
        if len(part):
            c = part["verdict"].value_counts()
            parts.append(f"{label}: " + ", ".join(f"{int(c[v])} {v}" for v in c.index))
    L.append(
        f"{len(claims)} cells: " + "; ".join(parts) + f'. "too few valid flights": fewer than {need} '
        'evaluable flights (diverged, non-finite or pre-alarmed), not assessed; "too few realizations": the '
        "interval straddles the target. The bounds below are the *one-sided* "
        f"{spec.level:.0%} bounds the verdict tests (each bound alone at {spec.level:.0%}; together a "
        f"two-sided {2 * spec.level - 1:.0%} interval), narrower than the two-sided {spec.level:.0%} "
        "intervals of the detection and false-alarm tables for the same cells.\n"
    )
    bad = claims[~claims["verdict"].isin(["supported", "refuted"])]
    if len(bad):
        b = bad.copy()
        b.insert(
            0, "sensor", ["fault-free" if k < 0 else target_name(int(k), sensors) for k in b["fault_sensor"]]
        )
        b["magnitude"] = [
            fmt_magnitude(m, magnitude_unit(s, t)) if s != "fault-free" else "0"
            for m, s, t in zip(b["magnitude"], b["sensor"], b["fault_type"])
        ]
        b = b.rename(
            columns={"lo": f"one-sided {spec.level:.0%} lower", "hi": f"one-sided {spec.level:.0%} upper"}
        )
        L.append(
            md_table(
                b[
                    [
                        "sensor",
                        "fault_type",
                        "magnitude",
                        "claim",
                        "verdict",
                        "estimate",
                        f"one-sided {spec.level:.0%} lower",
                        f"one-sided {spec.level:.0%} upper",
                        "n",
                        "n_needed",
                        "n_diverged",
                        "n_total",
                    ]
                ]
            )
            + "\n"
        )
    return L


def key_results(ctx: ReportContext, mdf: pd.DataFrame) -> list[str]:
    """The headline numbers, first thing in the report."""
    run, sensors, metrics, look, need, varying = ctx
    spec = run.spec
    decided = run.decided
    L = ["## Key results\n"]
    seen: dict[
        str, int
    ] = {}  # the same thresholds for several keys (tuned on one variant): one line, keys listed
    for key, th in run.thresholds.items():
        thr = ", ".join(f"{residual_label(i, sensors)} {t:.3g}" for i, t in enumerate(th["thresholds"]))
        same = repr((thr, th.get("validation")))
        if same in seen:
            L[seen[same]] = L[seen[same]].replace("): ", f", {key}): ", 1)
            continue
        seen[same] = len(L)
        line = f"- Thresholds ({key}): {thr}"
        val = th.get("validation")
        if val:
            verdict = f", verdict {val['verdict']}" if "verdict" in val else ""
            line += (
                f"; held-out false alarms {val['false_alarms']}/{val['n']} = {ci_text(val['far'], val['lo'], val['hi'])} "
                f"per flight (target {100 * val['target']:g} %{verdict})"
            )
        if th.get("startup_warning"):
            line += "; **start-up transient** in the tuning flights (section Thresholds)"
        L.append(line)
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    for _, r in fa.iterrows():
        var = f", variant {r['variant']}" if "variant" in r and decided["variant"].nunique() > 1 else ""
        L.append(
            f"- Sweep fault-free flights ({r['design']}, persistence {r['persistence']}, threshold scale "
            f"{r['threshold_scale']:g}{var}): false alarms {int(r['count'])}/{int(r['n'])} = "
            f"{ci_text(r['value'], r['lo'], r['hi'])} per flight" + _far_flag(spec, r)
        )
    L.append("")
    L += variant_overview(run, sensors, metrics, mdf)
    det = metrics[(metrics["metric"] == "detection_rate") & (metrics["fault_sensor"] >= 0)]
    for _, r in mdf.iterrows() if len(mdf) else iter(()):
        ft, k, sign = r["fault_type"], int(r["fault_sensor"]), int(r["sign"])
        unit = magnitude_unit(target_name(k, sensors), ft)
        vkeys = {kk: r[kk] for kk in VARIANT}
        cells = select_variant(
            det[
                (det["fault_type"] == ft)
                & (det["fault_sensor"] == k)
                & ((det["magnitude"] < 0) == (sign < 0))
            ],
            vkeys,
        )
        if ft == FaultType.STUCK:  # no magnitude: the one cell's detection, not a minimum detectable fault
            usable = cells[cells["n"] >= need]
            parts = [
                f"detected {int(usable['count'].sum())}/{int(usable['n'].sum())}"
                if len(usable)
                else "no detection rate"
            ]
        else:
            parts = [
                f"minimum detectable |m| (P(detect) ≥ {spec.detection_target:g}) {mdf_text(r, unit)}"
                + (f", fitted on {int(r['cells_used'])} cells" if r["status"] == "fitted" else "")
                + _fit_flag(r)
            ]
        ntot = ndiv = 0
        lost = []
        for _, c in cells.iterrows():
            cc = cell_counts(look[cell_key(c)])
            ntot += cc["n_total"]
            ndiv += cc["n_diverged"]
            if not c["n"] >= need:
                why = f"{cc['n_diverged']}/{cc['n_total']} diverged"
                if cc["n_pre_alarmed"]:
                    why += f", {cc['n_pre_alarmed']} pre-alarmed"
                lost.append(f"{fmt_magnitude(c['magnitude'], unit)} ({why})")
        parts.append(
            f"diverged {ndiv}/{ntot} flights"
            + (
                f"; no rate (too few evaluable flights: diverged or pre-alarmed) at {', '.join(lost)}"
                if lost
                else ""
            )
        )
        good = cells[cells["n"] >= need]
        withdet = good[good["count"] > 0]
        if len(withdet):
            # idxmax gives a row label (the stub: Hashable) and .loc of it a row (the stub: row or frame);
            # the metrics' rows carry unique int labels
            c = cast(pd.Series, withdet.loc[cast(int, withdet["magnitude"].abs().idxmax())])
            cell = look[cell_key(c)]
            dd = select_variant(
                decided[
                    (decided["fault_type"] == ft)
                    & (decided["fault_sensor"] == k)
                    & (decided["magnitude"] == c["magnitude"])
                ],
                vkeys,
            )
            parts.append(
                f"isolation at {fmt_magnitude(c['magnitude'], unit)} over {int(c['count'])} detected: correct "
                f"{rate_text(cell, 'isolation_accuracy')}, unknown {rate_text(cell, 'unknown_rate')}, "
                f"mis-isolated {rate_text(cell, 'misisolation_rate')} (decided instead: "
                f"{decided_instead(dd, sensors)})" + oracle_text(cell)
            )
        side = (
            ("m < 0" if sign < 0 else "m > 0")
            if (det["magnitude"] < 0).any() and ft != FaultType.STUCK
            else ""
        )
        vl = variant_label(vkeys, varying)
        head = " ".join(
            x for x in (f"{ft} on {target_name(k, sensors)}", side and f"({side})", vl and f"[{vl}]") if x
        )
        L.append(f"- **{head}**: " + "; ".join(parts))
    L.append("")
    return L
