"""The text of report.md: key results, the rate tables, MDF, claims, attribution of loop variants, rules."""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Sequence
from typing import cast

import numpy as np
import pandas as pd

from ...choices import FaultType, Rule
from ...io import to_json, versions
from ...sim.faults import target_name
from ..decisions.isolation import ORACLE_METRIC, decision_label
from ..decisions.metrics import LOSS_OF_CONTROL
from ..decisions.points import CELL_KEYS, Point, fault_free, point_scenario
from .bound import DetectionBound
from .common import (
    VARIANT,
    ReportContext,
    cell_key,
    ci_text,
    detection_window,
    key_value,
    md_table,
    mdf_text,
    select_variant,
    signature_text,
    variant_label,
    variants_of,
)
from .fault_types import fault_type_overview
from .headline import ORACLE_LABEL, cell_counts, claims_section, decided_instead, key_results, rate_text
from .plots import cell_magnitude, fmt_magnitude, magnitude_unit, residual_label
from .studies import attribution_section, rules_section, tolerance_section
from .summary import sensor_summary

__all__ = ["report_markdown"]


#: How each isolation rule decides (lpvjax.evaluate.decisions.rules), for the report's definitions.
_RULE_TEXT = {
    Rule.DIRECTIONAL: "rule `directional`: the onset response — each residual's largest value over the first "
    "0.1 s from the first alarm (causal: what a deployed monitor, which does not know the onset, "
    "can read; the on-line supervisor's window), normalized by its fault-free mean and spread — is "
    "matched to the fault direction of each sensor (least squares, non-negative amplitude); the "
    "best match is the isolated sensor, for every detected flight. The same rule on the 0.1 s "
    'after the *true* onset is reported apart ("' + ORACLE_LABEL + '"): it knows the onset, which a monitor '
    "does not, yet it is no upper bound — 0.1 s after its onset a slow fault (a drift) has barely begun, so "
    "anchored there the rule can isolate less well than from the first alarm",
    Rule.EARLIEST: "rule `earliest`: the alarms are read in time order; the first moment, within {w:g} s of the "
    "first alarm, at which the residuals alarmed so far equal exactly one incidence column isolates "
    "that sensor",
    Rule.WINDOW: "rule `window`, the paper's peak signature: the set of residuals alarming within {w:g} s of the "
    "first alarm in the detection interval; a unique match with an incidence column isolates that "
    "sensor",
}


def report_markdown(
    run,
    sensors,
    metrics,
    mdf,
    claims,
    aucs,
    figs,
    extra: list[str] | None = None,
    headline: list[str] | None = None,
    others: pd.DataFrame | None = None,
) -> str:
    """The text of report.md, section by section (``others``: the baseline detectors' cell metrics)."""
    spec = run.spec
    ctx = ReportContext.of(run, sensors, metrics, aucs)
    need, varying = ctx.need, ctx.varying
    win = detection_window(run.decided, spec.after_end)
    L = _intro(run, sensors)
    L += sensor_summary(ctx, mdf, claims)  # the one-page summary, first (report.html shows it first too)
    L += _definitions(spec, win, need)
    L += key_results(ctx, mdf)
    L.insert(len(L) - 1, _lost_control_line(metrics, sensors))
    if headline:  # the baseline detectors, one line after the GOS's key results
        L.insert(len(L) - 1, "\n".join(headline))
    L += fault_type_overview(ctx, others)
    L += _designs_section(run)
    L += _thresholds_section(run, sensors)
    L += attribution_section(run, sensors, spec)
    L += tolerance_section(run, sensors, spec)
    L += rules_section(run, sensors, spec)
    L += extra or []
    L += _detection_tables(ctx)
    L += _isolation_tables(ctx)
    L += _tracking_tables(ctx)
    L += _false_alarm_table(ctx)
    L += _mdf_section(spec, sensors, mdf, varying)
    L += claims_section(spec, sensors, claims, need)
    L += _figures_section(figs)
    L += _configuration_section(spec)
    return "\n".join(L)


def _intro(run, sensors: Sequence[str]) -> list[str]:
    """The report's title, what ran (points, wall time, realizations, intervals), the designs and the units."""
    spec = run.spec
    L: list[str] = [f"# Sweep report: {spec.name}\n"]
    if spec.description:
        L.append(spec.description + "\n")
    L.append(
        f"{run.ran} points simulated, {run.skipped} reused from `points/`; wall time {run.wall_seconds:.0f} s "
        f"(threshold tuning, simulation and aggregation; writing this report comes after). {spec.n} "
        f"realizations per point{f' and {spec.fault_free_n} per fault-free point' if spec.fault_free_n else ''} "
        f"(seed {spec.seed}, the same for every point: common random numbers), simulated in "
        f"{getattr(spec, 'dtype', 'float64')}"
        f"{' (`--dtype float64` for the reference precision; docs/scaling.md)' if getattr(spec, 'dtype', '') == 'float32' else ''}. "
        f"Intervals: {spec.level:.0%} {spec.method} for rates, Garwood for per-hour rates, bootstrap for delays "
        "and the minimum detectable fault.\n"
    )
    for name, d in run.designs.items():
        L.append(
            f"Design **{name}**: `{run.design_paths.get(name, '?')}`, hash `{getattr(d, 'hash', '')}`.\n"
        )
    L.append(
        "Magnitudes are in the faulty sensor's unit: m for x, y, z; rad for psi (drift: per second; gain: "
        "relative)"
        + (
            "; the IMU's channels in body axes, imu.ax, imu.ay, imu.az in m/s² (specific force) and imu.gx, "
            "imu.gy, imu.gz in rad/s"
            if (run.decided["fault_sensor"] >= len(sensors)).any()
            else ""
        )
        + ". Residual r¬s is the GOS member that excludes sensor s (it should stay quiet for a fault "
        "on s, Table 2); signatures list the residuals that alarmed.\n"
    )
    return L


def _lost_control_line(metrics: pd.DataFrame, sensors) -> str:
    """One key-results line: how many flights lost control (diverged, or came far from the reference), and in
    which cells (the most first)."""
    m = metrics[metrics["metric"] == "lost_control_rate"]
    k, n = int(m["count"].sum()), int(m["n"].sum())
    div = int(metrics.loc[metrics["metric"] == "n_diverged", "value"].sum())
    what = f"diverged or more than {LOSS_OF_CONTROL:g} m from the reference at some sample (true position)"
    if k == 0:
        return f"- **Loss of control**: none of the {n} flights ({what})."
    worst = m[m["count"] > 0].sort_values("count", ascending=False, kind="stable")
    cells = [
        f"{r['fault_type']} {target_name(int(r['fault_sensor']), sensors) if r['fault_sensor'] >= 0 else 'fault-free'}"
        + (f" {r['magnitude']:g}" if r["fault_type"] != FaultType.STUCK and r["fault_sensor"] >= 0 else "")
        + f" {int(r['count'])}/{int(r['n'])}"
        for _, r in worst.head(8).iterrows()
    ]
    more = f", and {len(worst) - 8} more cells" if len(worst) > 8 else ""
    return (
        f"- **Loss of control: {k} of {n} flights** ({div} diverged, {k - div} more that did not diverge; {what}; "
        f"they keep their decisions in the rates above): {', '.join(cells)}{more} (`lost_control_rate` in "
        "`summary.csv`)."
    )


def _definitions(spec, win: float, need: int) -> list[str]:
    """The section "Definitions": diverged, false alarm, pre-alarmed, detection, isolation."""
    L: list[str] = []
    L.append("## Definitions\n")
    L.append(
        "- **Diverged**: the simulated state ran away (a position beyond 1e3 m or a tilt reaching π/2); it has "
        "no decision and is neither a detection nor a miss, but its rate is a result: every rate table has a "
        "diverged column and the detection figure a diverged panel. **Lost control**: diverged, or the true "
        f"position more than {LOSS_OF_CONTROL:g} m from the reference at some sample (such a flight keeps its "
        "decision; Key results say how many).\n"
        "- **False alarm**: an alarm in [eval_start, onset) of a faulty flight, anywhere in [eval_start, T] of "
        "a fault-free one. **Pre-alarmed**: a faulty flight with a false alarm; its post-onset alarms cannot "
        "be told from one still active at onset (the simulator records first alarm times only), so it is "
        "left out of detection, delay and isolation and counted in its own column.\n"
        "- **Detection**: a new alarm in the detection interval [onset, stop) — stop = fault end"
        + (f" + {spec.after_end:g} s" if spec.after_end else "")
        + f" for a fault that ends, else T (here {win:g} s after onset) — on a residual that responds to "
        'the fault (its incidence column). Alarms only on other residuals are counted as "only r¬s". '
        f"Rates are over the evaluable flights (valid, not pre-alarmed); a cell with fewer than {need} "
        "(the number with which the detection claim could be supported at all) is shown as n/a.\n"
        f"- **Isolation** ({_RULE_TEXT[spec.rules[0]].format(w=spec.window)}); correct, unknown and "
        "mis-isolated add up to the detected flights"
        + (
            f"; the other rules ({', '.join(spec.rules[1:])}) decide the same flights in the section "
            '"Isolation rules compared"'
            if len(spec.rules) > 1
            else ""
        )
        + ".\n"
    )
    return L


def _designs_section(run) -> list[str]:
    """The section "Designs": each design's γ bounds and, for an imported one, its provenance."""
    L: list[str] = []
    L.append("## Designs\n")
    for name, d in run.designs.items():
        meta = d.meta
        gam = lambda v: "n/a (imported)" if v is None else f"{v:.4g}"  # noqa: E731  (imported parts: no LMI bound)
        bank = ", ".join(f"{'r¬' + b['excluded']}: {gam(b.get('gamma'))}" for b in meta.get("bank", []))
        prov = meta.get("provenance") or {}
        gobs = None if "observer" in prov.get("parts_imported", []) else meta.get("gamma", math.nan)
        gctl = None if "controller" in prov.get("parts_imported", []) else meta.get("gamma_c", math.nan)
        L.append(
            f"- **{name}** (`{run.design_paths.get(name, '?')}`, hash `{str(getattr(d, 'hash', ''))}`): "
            f"observer γ = {gam(gobs)}, controller γ_c = {gam(gctl)}; bank γ: {bank}"
        )
        if prov:
            hinf = ", ".join(f"{k}: {v:.4g}" for k, v in (meta.get("hinf_sweep") or {}).items())
            L.append(
                f"  - imported from {prov.get('source')} (`{prov.get('file', '?')}`): "
                f"{', '.join(prov.get('parts_imported', []))}; the rest from the base design "
                f"`{(prov.get('base') or {}).get('design_hash', '?')[:12]}`; LMI certificates not applicable to "
                f"the imported parts; measured ‖d → r‖∞: {hinf}"
            )
    L.append("")
    return L


def _thresholds_section(run, sensors) -> list[str]:
    """The section "Thresholds": each loop's thresholds, their held-out validation and calibration."""
    spec = run.spec
    L: list[str] = []
    L.append("## Thresholds\n")
    if getattr(spec, "tune_variant", None):
        L.append(
            f"Every variant's thresholds were tuned on the loop of variant `{spec.tune_variant}` "
            "([thresholds] tune_variant); the entries of the other variants repeat them.\n"
        )
    for key, th in run.thresholds.items():
        thr = ", ".join(f"{residual_label(i, sensors)}: {t:.4g}" for i, t in enumerate(th["thresholds"]))
        L.append(
            f"- {key}: {thr} (persistence {th.get('persistence')}, target FAR {th.get('far_target')} per flight "
            f"{th.get('far_guarantee', 'on average')}, correction {th.get('correction')}, tuned on "
            f"n = {th.get('n')}, seed {th.get('seed')})"
        )
        val = th.get("validation")
        if val:
            if "verdict" in val and "upper" in val:
                verdict = (
                    f"verdict **{val['verdict']}** (one-sided {val['level']:.0%} upper bound "
                    f"{val['upper']:.3g} vs target {val['target']:g})"
                )
            else:
                verdict = (
                    "target inside the interval"
                    if val["contains_target"]
                    else "**target outside the interval**"
                )
            L.append(
                f"  - held-out validation: {val['false_alarms']}/{val['n']} flights with a false alarm = "
                f"{ci_text(val['far'], val['lo'], val['hi'])} — {verdict}"
            )
        for c in th.get("calibration") or []:
            L.append(
                f"  - calibration, target {100 * c['target']:g} %: held-out {c['false_alarms']}/{c['n']} = "
                f"{ci_text(c['far'], c['lo'], c['hi'])} ({c['verdict']})"
            )
        if th.get("startup_warning"):
            L.append(f"  - **start-up warning** of its tuning flights: {th['startup_warning']}")
    L.append("")
    return L


def _figures_section(figs) -> list[str]:
    """The section "Figures": each figure with its caption."""
    L: list[str] = []
    L.append("## Figures\n")
    for cap, path in figs:
        L.append(f"![{cap}]({path})\n\n*{cap}*\n")
    return L


def _configuration_section(spec) -> list[str]:
    """The section "Configuration": the spec, the effective base scenario, the resolved spec, versions, files."""
    L: list[str] = []
    L.append("## Configuration\n")
    L.append(f"Spec: `{spec.source}`\n")
    L.append("```toml\n" + (spec.text.strip() or "# (built from a dictionary)") + "\n```\n")
    try:
        base = point_scenario(fault_free(Point()), spec.scenario).to_dict()
        base.pop("faults", None)
        base.pop("name", None)
        L.append(
            "Effective base scenario of every point (built-in `fault-free` with `[scenario]` applied; each "
            "point adds its fault and disturbance). Decisions: persistence per cell (grid default 1), "
            f"isolation window {spec.window:g} s, detections up to the fault's end + {spec.after_end:g} s:\n"
        )
        L.append(
            "```text\n" + "\n".join(f"{k}: {json.dumps(v)}" for k, v in sorted(base.items())) + "\n```\n"
        )
    except Exception as exc:  # the report never fails on this
        L.append(f"(effective scenario unavailable: {exc})\n")
    L.append("Resolved:\n")
    L.append("```json\n" + to_json(spec.config()).strip() + "\n```\n")
    L.append("Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()) + "\n")
    L.append(
        "Files: `results.parquet` (tidy: cell × metric with bounds), `summary.csv` (one row per cell; "
        "`enough_valid` false: rates blanked), `confusion.csv`, `mdf.csv`, `claims.csv`, `points/` "
        "(per-realization decisions), `figures/` (PNG; `lpvjax sweep --pdf` adds PDF).\n"
    )
    return L


def _faulty_cells(metrics: pd.DataFrame, ft: str, v: dict) -> pd.DataFrame:
    m = metrics[
        (metrics["metric"] == "n_total") & (metrics["fault_type"] == ft) & (metrics["fault_sensor"] >= 0)
    ]
    m = select_variant(m, v)
    return m.assign(_a=m["magnitude"].abs()).sort_values(["fault_sensor", "_a", "magnitude"])


def _cell_tables(metrics, look, need, varying, row) -> list[str]:
    """One markdown table per fault type and variant, one row per faulty cell: ``row(ft, v, r, cell, k, ok)``
    builds it (``r`` the cell's keys, ``cell`` its metrics, ``k`` the sensor, ``ok`` enough evaluable flights)."""
    L = []
    for ft in sorted(metrics.loc[metrics["fault_sensor"] >= 0, "fault_type"].unique()):
        for v in variants_of(metrics):
            cells = _faulty_cells(metrics, ft, v)
            if cells.empty:
                continue
            L.append(f"**{ft}** faults{', ' + variant_label(v, varying) if varying else ''}:\n")
            rows = []
            for _, r in cells.iterrows():
                cell = look[cell_key(r)]
                det = cell.get("detection_rate")
                rows.append(row(ft, v, r, cell, int(r["fault_sensor"]), det is not None and det.n >= need))
            L.append(md_table(pd.DataFrame(rows)) + "\n")
    return L


def _detection_tables(ctx: ReportContext) -> list[str]:
    run, sensors, metrics, look, need, varying = ctx
    far = getattr(run.spec, "far", None) if getattr(run.spec, "threshold_file", None) is None else None
    win = detection_window(run.decided, run.spec.after_end)
    bound = DetectionBound(getattr(run, "designs", None) or {}, far or math.nan, win)

    def efficiency(ft, r, k: int, det, ok) -> dict[str, str]:
        pd_b = bound.probability(str(r["design"]), ft, k, float(r["magnitude"])) if far else None
        if pd_b is None:
            return {"bound P_D": "–", "measured / bound": "–"}
        return {
            "bound P_D": f"{pd_b:.3f}",
            "measured / bound": f"{det.value / pd_b:.2f}" if ok and det is not None and pd_b > 0 else "–",
        }

    def row(ft, v, r, cell, k: int, ok):
        c = cell_counts(cell)
        det, dm, dp, auc = (cell.get(m) for m in ("detection_rate", "delay_median", "delay_p90", "auc"))
        return {
            "sensor": target_name(k, sensors),
            "magnitude": cell_magnitude(ft, r["magnitude"], target_name(k, sensors)),
            "flights": c["n_total"],
            "diverged": f"{c['n_diverged']} = " + rate_text(cell, "diverged_rate"),
            "valid": c["n_valid"],
            "pre-alarmed": c["n_pre_alarmed"],
            "detection rate": (f"{int(det.count)}/{int(det.n)} = " + ci_text(det.value, det.lo, det.hi))
            if ok
            else rate_text(cell, "detection_rate", need),
            "only r¬s": int(cell["other_alarm_rate"].count) if ok and "other_alarm_rate" in cell else "–",
            "delay median (s)": ci_text(dm.value, dm.lo, dm.hi, pct=False) if ok and dm is not None else "–",
            "delay p90 (s)": ci_text(dp.value, dp.lo, dp.hi, pct=False) if ok and dp is not None else "–",
            "AUC": f"{auc.value:.3g}" if ok and auc is not None else "–",
        } | efficiency(ft, r, k, det, ok)

    return [
        "## Detection per sensor and signed magnitude\n",
        f"flights = all realizations of the cell; diverged = the state ran away (share of all flights; loss of control, "
        f"diverged or more than {LOSS_OF_CONTROL:g} m off, is in Key results); "
        f"pre-alarmed = false alarm before onset (left out); detection over the evaluable flights (valid, not "
        f"pre-alarmed), n/a below {need}; only r¬s = flights whose only alarms were on r¬s, the residual "
        "outside the faulty sensor s's incidence column (not a detection); delays of the detected flights in "
        "s after onset; AUC over the post-onset window (ROC figure). bound P_D: the detection probability of "
        "the matched-filter bound (a test that knew the onset and profile, at the per-flight false-alarm target "
        f"{far if far else 'of a spec that tunes its thresholds'}, over the detection window of {win:g} s; biases "
        "and drifts on the IMU-driven design's sensors and IMU channels, the largest over the yaws for an IMU "
        "fault; docs/faults.md §3); measured / bound: the detection rate over it, the test's efficiency "
        "(below 1: what the data would allow and the test leaves).\n",
    ] + _cell_tables(metrics, look, need, varying, row)


def _tracking_tables(ctx: ReportContext) -> list[str]:
    """The section "Tracking": per faulty cell, each tracked output's RMSE over [onset, T] and its change from
    the same flight before onset, mean over the valid flights with its bootstrap interval; the fault-free
    flights' RMSE over the whole evaluated flight for reference."""
    run, sensors, metrics, look, need, varying = ctx
    tracked = list(next(iter(run.designs.values())).tracked) if run.designs else []
    tracked = [s for s in tracked if (metrics["metric"] == f"track_{s}_rmse").any()]
    if not tracked:
        return []

    def unit(s: str) -> str:
        return "rad" if s in ("psi", "theta", "phi") else "m"

    def row(ft, v, r, cell, k: int, ok):
        out = {
            "sensor": target_name(k, sensors),
            "magnitude": cell_magnitude(ft, r["magnitude"], target_name(k, sensors)),
            "valid": cell_counts(cell)["n_valid"],
        }
        for s in tracked:
            m, d = cell.get(f"track_{s}_rmse"), cell.get(f"track_{s}_rmse_dev")
            out[f"{s} RMSE ({unit(s)})"] = ci_text(m.value, m.lo, m.hi, pct=False) if m is not None else "–"
            out[f"{s} change"] = ci_text(d.value, d.lo, d.hi, pct=False) if d is not None else "–"
        return out

    free = metrics[(metrics["fault_sensor"] < 0)]
    ref = []
    for s in tracked:
        f = free[free["metric"] == f"track_{s}_rmse"]
        if len(f):
            r0 = f.iloc[0]
            ref.append(f"{s} {ci_text(r0['value'], r0['lo'], r0['hi'], pct=False)} {unit(s)}")
    return [
        "## Tracking\n",
        "What the fault does to tracking: each tracked output's RMSE (true state against the reference) over "
        "the post-onset window [onset, T], and its change from the same flight's RMSE before onset (the "
        "deviation the fault causes), means over the valid flights with bootstrap intervals "
        f"(level {run.spec.level:g}); no supervisor unless the variant says so."
        + (f" Fault-free flights, whole evaluated flight: {', '.join(ref)}." if ref else "")
        + "\n",
    ] + _cell_tables(metrics, look, need, varying, row)


def _isolation_tables(ctx: ReportContext) -> list[str]:
    run, sensors, metrics, look, need, varying = ctx
    decided = run.decided

    def row(ft, v, r, cell, k: int, ok):
        c = cell_counts(cell)
        dd = select_variant(
            decided[
                (decided["fault_type"] == ft)
                & (decided["fault_sensor"] == k)
                & (decided["magnitude"] == r["magnitude"])
            ],
            v,
        )
        return {
            "sensor": target_name(k, sensors),
            "magnitude": cell_magnitude(ft, r["magnitude"], target_name(k, sensors)),
            "detected": int(cell["detection_rate"].count) if ok else "n/a",
            "correct (from the first alarm)": rate_text(cell, "isolation_accuracy") if ok else "n/a",
            "unknown": rate_text(cell, "unknown_rate") if ok else "n/a",
            "mis-isolated": rate_text(cell, "misisolation_rate") if ok else "n/a",
            "decided instead": decided_instead(dd, sensors) if ok else "–",
            "diverged": f"{c['n_diverged']}/{c['n_total']}",
        } | ({ORACLE_LABEL: rate_text(cell, ORACLE_METRIC) if ok else "n/a"} if oracle else {})

    oracle = bool((metrics["metric"] == ORACLE_METRIC).any())

    L = [
        "## Isolation\n",
        "Over the detected flights of each cell: correct, unknown (signature matches no incidence column) and "
        'mis-isolated (another sensor decided) add up to the detected flights; "decided instead" lists the '
        "mis-isolations by sensor."
        + (
            f' "{ORACLE_LABEL}": the directional rule on the residuals after the true onset instead of the '
            "first alarm, over the same detected flights — a reference that needs the onset, which a deployed "
            "monitor does not know; not a decision."
            if oracle
            else ""
        )
        + "\n",
    ]
    L += _cell_tables(metrics, look, need, varying, row)
    L += _residual_table(ctx)
    return L


def _residual_table(ctx: ReportContext) -> list[str]:
    """Which residuals fire, and the systematic mis-isolations they explain."""
    run, sensors, metrics, look, need, varying = ctx
    decided = run.decided
    p = len(sensors)
    col = "alarm_signature" if "alarm_signature" in decided.columns else "signature"
    L = [
        "### Which residuals fire\n",
        f"Share of the detected flights in which each residual alarmed within {run.spec.window:g} s of the first "
        "alarm; * marks the residual Table 2 says stays quiet for the faulty sensor (r¬s for a fault on s). The "
        "peak-signature rule decides the sensor whose residual is the one left out, so when another residual is "
        "the quiet one it decides that other sensor; `decided` is the primary rule's commonest decision for the "
        "commonest set of alarms.\n",
    ]
    rows, notes = [], []
    v = decided[
        (decided["status"] == "ok") & (decided["fault_sensor"] >= 0) & decided["detected"].astype(bool)
    ]
    if "pre_alarmed" in v:
        v = v[~v["pre_alarmed"].astype(bool)]
    for fk, g in v.groupby(["fault_type", "fault_sensor"], sort=True):
        ft, k = cast("tuple[str, int]", fk)  # the stub types group keys as Hashable
        keep = []
        for (mag,), gm in g.groupby(["magnitude"], sort=True):
            ok = [
                look.get(key, {}).get("detection_rate")
                for key in {
                    tuple(key_value(x) for x in t) for t in gm[CELL_KEYS].itertuples(index=False, name=None)
                }
            ]
            if all(o is not None and o.n >= need for o in ok):
                keep.append(gm)
                sig = np.array([[c == "1" for c in s] for s in gm[col]], bool)
                common, cnt = Counter(gm[col]).most_common(1)[0]
                row = {
                    "fault": ft,
                    "sensor": target_name(k, sensors),
                    "magnitude": fmt_magnitude(mag, magnitude_unit(target_name(k, sensors), ft)),
                    "detected": len(gm),
                }
                for j in range(p):
                    row[residual_label(j, sensors)] = f"{100 * sig[:, j].mean():.0f} %" + (
                        "*" if j == k else ""
                    )
                iso = int(Counter(gm.loc[gm[col] == common, "isolated"]).most_common(1)[0][0])
                row["commonest alarms"] = (
                    f"{signature_text(common, sensors)} ({cnt}) → decided {decision_label(iso, sensors)}"
                )
                rows.append(row)
        if not keep:
            continue
        gg = pd.concat(keep)
        wrong = gg[(gg["isolated"] >= 0) & (gg["isolated"] != k)]
        if k >= p and len(wrong):  # a fault of the IMU: every filter reads it, no residual stays quiet
            j, nj = Counter(int(x) for x in wrong["isolated"]).most_common(1)[0]
            notes.append(
                f"- {ft} faults on **{target_name(k, sensors)}**: the IMU feeds every kinematic filter, so no "
                f"residual stays quiet for it and no sensor isolation is right: {len(wrong)} of {len(gg)} "
                f"detected flights were put on a position sensor, {nj} on **{sensors[j]}**."
            )
        elif len(wrong) >= max(5, 0.1 * len(gg)):
            j, nj = Counter(int(x) for x in wrong["isolated"]).most_common(1)[0]
            sig = np.array([[c == "1" for c in s] for s in gg[col]], bool)
            share = sig.mean(axis=0)
            quiet = int(np.argmin(share))
            head = (
                f"- {ft} faults on **{sensors[k]}**: {len(wrong)} of {len(gg)} detected flights mis-isolated, "
                f"{nj} as **{sensors[j]}**. "
            )
            if quiet != k:
                notes.append(
                    head + f"The quietest residual is {residual_label(quiet, sensors)} (in "
                    f"{100 * share.min():.0f} % of the alarm sets), while {residual_label(k, sensors)}, the "
                    f"one that should stay quiet, is in {100 * share[k]:.0f} %."
                )
            else:
                notes.append(
                    head + f"{residual_label(k, sensors)}, the residual that should stay quiet, is the "
                    f"quietest (in {100 * share[k]:.0f} % of the alarm sets): the alarms point the right "
                    "way and the mis-isolations are the primary rule's, at magnitudes whose onset jump "
                    "is close to the fault-free floor (docs/attribution.md)."
                )
    if rows:
        L.append(md_table(pd.DataFrame(rows).fillna("")) + "\n")
    if notes:
        L.append("Systematic mis-isolations:\n")
        L += notes
        L.append(
            "\nThe residuals respond to the closed-loop reaction to the fault, not only to the fault itself: the "
            "controller acts on the observer's polluted estimate and moves the vehicle, and that motion "
            "excites the members that can see it (paper-notes §20). A measured example, from the loop that "
            "rotated the inputs with the measured yaw: an x bias drove the vehicle mainly along y, so r¬y "
            "stayed quietest and the signature matched y's column; with true-state feedback the same faults "
            "were isolated as Table 2 says (docs/paper-notes.md §27). Faults too small to alarm at onset "
            "(the directional rule's information is the onset jump) are decided from that later reaction.\n"
        )
    return L


def _false_alarm_table(ctx: ReportContext) -> list[str]:
    run, sensors, metrics, look = ctx[:4]
    L = [
        "## False alarms\n",
        "Fault-free cells (the twins: whole evaluated flight [eval_start, T]). The simulator records each "
        "residual's first alarm time, not the number of alarm events, so the per-hour rate counts **flights "
        "with a false alarm per flight-hour** of exposure (Garwood interval), not alarm events. A faulty cell's "
        "flights before onset are the same flights as its twin's (common seeds); they appear as pre-alarmed "
        "in the detection table.\n",
    ]
    rows = []
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    varying = [k for k in VARIANT if fa[k].astype(str).nunique() > 1]
    for _, r in fa.iterrows():
        cell = look[cell_key(r)]
        c = cell_counts(cell)
        ph = cell.get("false_alarm_flights_per_hour")
        rows.append(
            {
                **{k: r[k] for k in varying},
                "flights": c["n_total"],
                "diverged": f"{c['n_diverged']} = " + rate_text(cell, "diverged_rate"),
                "valid": c["n_valid"],
                "with a false alarm": int(r["count"]),
                "per flight": ci_text(r["value"], r["lo"], r["hi"]),
                "flights with a false alarm per flight-hour": (
                    f"{ph.value:.3g} [{ph.lo:.3g}, {ph.hi:.3g}] over {ph.n:.3g} h"
                )
                if ph is not None
                else "–",
            }
        )
    if rows:
        L.append(md_table(pd.DataFrame(rows)) + "\n")
    return L


def _mdf_section(spec, sensors, mdf, varying) -> list[str]:
    if not len(mdf):
        return []
    L = [
        f"## Minimum detectable fault (detection probability ≥ {spec.detection_target:g})\n",
        "A logistic curve in log-magnitude fitted by maximum likelihood to the detection counts of all used "
        "magnitudes of one sensor and sign at once; the MDF is where it crosses the target, with a "
        f"{spec.level:.0%} parametric-bootstrap interval (joint over the grid). Cells with fewer evaluable flights "
        'than the claim needs are left out ("left out"). Fit p: deviance goodness of fit (small: the curve '
        "does not describe the cells; NaN with 2 cells). Grid reading: the smallest used grid magnitude from "
        "which the observed rate stays ≥ target (no interval; for reference only).\n",
    ]
    rows = []
    for _, r in mdf.iterrows():
        unit = magnitude_unit(r["sensor"], r["fault_type"])
        rows.append(
            {
                "fault": r["fault_type"],
                "sensor": r["sensor"],
                "sign": "m < 0" if r["sign"] < 0 else "m > 0",
                **{k: r[k] for k in varying},
                f"MDF [{spec.level:.0%} CI]": mdf_text(r, unit),
                "cells used": int(r["cells_used"]),
                "left out": r["excluded"] or "–",
                "fit p": r["fit_p"],
                "grid reading": (
                    f"{r['grid_mdf']:g} {unit}" if r["grid_mdf"] == r["grid_mdf"] else "not reached"
                ),
            }
        )
    L.append(md_table(pd.DataFrame(rows)) + "\n")
    return L
