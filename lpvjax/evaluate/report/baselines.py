"""The report section "Does the LMI machinery buy anything? GOS vs baseline detectors" (paired, same flights)."""

from __future__ import annotations

import math

import pandas as pd

from ...choices import DETECTORS, Detector
from ...sim.faults import fault_targets
from ..decisions.baselines import baseline_table, detectors_of, false_alarm_pairs
from .bound import DetectionBound
from .common import detection_window, fault_rows, md_table, mdf_text
from .plots import magnitude_unit

__all__ = ["baselines_report", "baselines_section", "baselines_headline"]


def baselines_report(run, sensors, spec, mdf: pd.DataFrame) -> tuple[list[str], list[str]]:
    """``(section, headline)``: the section and its Key-results line, from one paired table (bootstraps and
    tests run once)."""
    if len(detectors_of(run.decided)) < 2:
        return [], []
    t = baseline_table(run.decided, sensors, spec.level, spec.seed)
    return baselines_section(run, sensors, spec, mdf, t), baselines_headline(run, sensors, spec, mdf, t)


def _bound_column(run, sensors, spec, t: pd.DataFrame) -> list[str]:
    """Per row of the paired table, the bound's detection probability of its cell
    (:class:`lpvjax.evaluate.report.bound.DetectionBound`; ``–`` where it is not computed)."""
    far = getattr(spec, "far", None) if getattr(spec, "threshold_file", None) is None else None
    if not far:
        return ["–"] * len(t)
    bound = DetectionBound(
        getattr(run, "designs", None) or {}, far, detection_window(run.decided, spec.after_end)
    )
    names = fault_targets(sensors, reads_imu=True)
    first = str(next(iter(getattr(run, "designs", None) or {"": None})))
    out = []
    for _, r in t.iterrows():
        design = str(r["design"]) if "design" in t.columns else first
        k = names.index(str(r["sensor"])) if str(r["sensor"]) in names else -1
        pd_b = bound.probability(design, str(r.get("fault_type", "bias")), k, float(r["magnitude"]))
        out.append("–" if pd_b is None else f"{pd_b:.3f}")
    return out


def _pct(x: float | None) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f} %"


def baselines_headline(run, sensors, spec, mdf: pd.DataFrame, t: pd.DataFrame | None = None) -> list[str]:
    """One Key-results line: each baseline's MDF per sensor beside the GOS's, and the paired verdict counts."""
    d = run.decided
    dets = detectors_of(d)
    if len(dets) < 2:
        return []
    t = baseline_table(d, sensors, spec.level, spec.seed) if t is None else t
    parts = []
    if mdf is not None and len(mdf) and "detector" in mdf:
        m = mdf[(mdf["fault_type"] == mdf["fault_type"].iloc[0]) & (mdf["sign"] > 0)]
        for det in dets:
            txt = []
            for k, s in fault_rows(sensors, m):
                r = m[(m["detector"] == det) & (m["fault_sensor"] == k)]
                if len(r):
                    unit = magnitude_unit(s, r["fault_type"].iloc[0])
                    txt.append(f"{s} {mdf_text(r.iloc[0], unit).split(' [')[0].split(' (')[0]}")
            parts.append(f"{det}: " + ", ".join(txt))
    sig = lambda col, better: int(((t[col] < 0.05) & better).sum()) if len(t) else 0  # noqa: E731
    counts = ""
    if len(t):
        counts = (
            f"; over {len(t)} cell × baseline pairs the GOS detects significantly more often in "
            f"{sig('p_det', t['det_gos'] > t['det_base'])}, less often in {sig('p_det', t['det_gos'] < t['det_base'])}, "
            f"isolates correctly more often in {sig('p_iso', t['iso_gos'] > t['iso_base'])}, less often in "
            f"{sig('p_iso', t['iso_gos'] < t['iso_base'])}"
        )
    return [
        '- Baseline detectors on the same flights (section "GOS vs baseline detectors"), minimum detectable '
        "fault — " + "; ".join(parts) + counts + " (McNemar, p < 0.05)"
    ]


def baselines_section(run, sensors, spec, mdf: pd.DataFrame, t: pd.DataFrame | None = None) -> list[str]:
    """The section (empty when the sweep has no baseline detector)."""
    d = run.decided
    dets = detectors_of(d)
    if len(dets) < 2:
        return []
    L = [
        "## GOS vs baseline detectors (same flights)\n",
        "Every detector is scored on the same flights of each cell (the same seed: same disturbance, faults and "
        "plant; a loop without a supervisor flies them once and scores every detector on them); only the "
        "statistic the alarms are raised on differs, and each detector's thresholds are tuned by the same "
        f"procedure to the same per-flight false-alarm target ({spec.far:g}, {spec.correction}) on the same tuning "
        "flights, then validated on the same held-out flights. Baselines:\n",
    ]
    L += [f"- `{k}`: {DETECTORS[k].label if k in DETECTORS else k}." for k in dets[1:]]
    L.append(
        "\nA baseline detects when any of its statistics alarms in the detection interval, and isolates by its "
        "textbook reading of the alarms (rule `earliest`): `innovation` the sensor whose own normalized "
        "innovation alarms first (the measurement an EKF's innovation gate rejects; a flight detected on "
        "another sensor's innovation only is not isolated), `cusum` the GOS signature of the first CUSUMs to "
        f"alarm (no isolation window: a CUSUM's statistics cross their thresholds seconds apart). The GOS isolates with its primary rule (`{spec.rules[0]}`). The figures and every other "
        "section of this report describe the GOS only.\n"
    )
    # thresholds and false alarms
    rows = []
    for key, th in run.thresholds.items():
        det = th.get("detector", Detector.GOS)
        val = th.get("validation") or {}
        tb = th.get("textbook_gate")
        rows.append(
            {
                "thresholds": key,
                "detector": det,
                "held-out FAR": f"{val.get('false_alarms', '?')}/{val.get('n', '?')} = {_pct(val.get('far'))} "
                f"[{_pct(val.get('lo'))}, {_pct(val.get('hi'))}]"
                if val
                else "not validated",
                "verdict": val.get("verdict", ""),
                "at the textbook gate": (
                    f"{tb['false_alarms']}/{tb['n']} = {_pct(tb['far'])} "
                    f"[{_pct(tb['lo'])}, {_pct(tb['hi'])}] at {tb['gate']:g} σ"
                )
                if tb
                else "",
            }
        )
    L.append(
        "Thresholds per detector (held-out fault-free flights; for `innovation` also the false-alarm rate at "
        "the textbook 5-σ innovation gate of PX4 EKF2 / ArduPilot EKF3, untuned):\n"
    )
    L.append(md_table(pd.DataFrame(rows)) + "\n")
    fa = false_alarm_pairs(d, spec.level)
    if len(fa):
        show = fa.assign(
            **{
                "GOS FAR": [f"{a}/{n} = {_pct(r)}" for a, n, r in zip(fa["fa_gos"], fa["n"], fa["far_gos"])],
                "baseline FAR": [
                    f"{a}/{n} = {_pct(r)}" for a, n, r in zip(fa["fa_base"], fa["n"], fa["far_base"])
                ],
                "McNemar p": fa["p_far"],
            }
        )
        keep = (
            ["detector"]
            + [c for c in ("variant", "persistence") if show[c].nunique() > 1]
            + ["GOS FAR", "baseline FAR", "McNemar p"]
        )
        L.append("False alarms on the sweep's fault-free flights (paired):\n")
        L.append(md_table(show[keep]) + "\n")
    t = baseline_table(d, sensors, spec.level, spec.seed) if t is None else t
    if t.empty:
        return L
    vary = [c for c in ("fault_type", "variant", "persistence", "onset", "design") if t[c].nunique() > 1]
    show = pd.DataFrame(
        {
            "detector": t["detector"],
            **{c: t[c] for c in vary},
            "sensor": t["sensor"],
            "magnitude": t["magnitude"],
            "n": t["n"],
            "GOS det": t["det_gos"].map(_pct),
            "baseline det": t["det_base"].map(_pct),
            "bound P_D": _bound_column(run, sensors, spec, t),
            "only GOS": t["gos_only"],
            "only baseline": t["base_only"],
            "McNemar p": t["p_det"],
            "GOS iso": t["iso_gos"].map(_pct),
            "baseline iso": t["iso_base"].map(_pct),
            "iso p": t["p_iso"],
            "GOS delay (s)": t["delay_gos"],
            "baseline delay (s)": t["delay_base"],
            "Δ delay (s) [CI]": [
                (
                    ""
                    if math.isnan(e)
                    else f"{e:+.3g}" + ("" if math.isnan(lo) else f" [{lo:+.3g}, {hi:+.3g}]")
                )
                for e, lo, hi in zip(t["d_delay"], t["d_lo"], t["d_hi"])
            ],
            "delay p": t["p_delay"],
        }
    )
    sig = t["p_det"] < 0.05
    better = int((sig & (t["det_gos"] > t["det_base"])).sum())
    worse = int((sig & (t["det_gos"] < t["det_base"])).sum())
    faster = int(((t["p_delay"] < 0.05) & (t["d_delay"] > 0)).sum())
    slower = int(((t["p_delay"] < 0.05) & (t["d_delay"] < 0)).sum())
    iso_b = int(((t["p_iso"] < 0.05) & (t["iso_gos"] > t["iso_base"])).sum())
    iso_w = int(((t["p_iso"] < 0.05) & (t["iso_gos"] < t["iso_base"])).sum())
    L.append(
        f"Detection per faulty cell, paired (flights evaluable under both; McNemar exact below 25 discordant "
        "pairs). Δ delay: median over the flights both detected of (baseline − GOS) delay, with its "
        f"{spec.level:.0%} bootstrap interval and the Wilcoxon signed-rank p-value (positive: the GOS is faster). "
        "bound P_D: the detection probability of the matched-filter bound for the cell (section Detection per "
        "sensor and signed magnitude; `–` where it is not computed), which no detector exceeds. Over "
        f"{len(t)} cell × baseline pairs the GOS detects significantly more often (p < 0.05) in {better}, "
        f"less often in {worse}; it is significantly faster in {faster}, slower in {slower}; it isolates "
        f"correctly significantly more often in {iso_b}, less often in {iso_w} (`iso`: correctly isolated / "
        "evaluable flights, McNemar `iso p`).\n"
    )
    L.append(md_table(show) + "\n")
    if mdf is not None and len(mdf) and "detector" in mdf:
        m = mdf[mdf["fault_type"] == mdf["fault_type"].iloc[0]]
        piv = []
        for (s, det), g in m.groupby(["sensor", "detector"], sort=False):
            piv.append(
                {
                    "sensor": s,
                    "detector": det,
                    "MDF": mdf_text(g.iloc[0], magnitude_unit(s, m["fault_type"].iloc[0])),
                }
            )
        if piv:
            L.append(
                f"Minimum detectable {m['fault_type'].iloc[0]} fault per detector (detection target "
                f"{spec.detection_target:g}; magnitude units of the sensor, bootstrap interval):\n"
            )
            L.append(md_table(pd.DataFrame(piv)) + "\n")
    return L
