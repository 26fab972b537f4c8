"""The report's overview of loop variants: per variant the false alarms, the pre-alarmed share and the minimum
detectable fault per sensor, side by side (robustness sweeps: an uncertain plant, gusts)."""

from __future__ import annotations

import pandas as pd

from .common import ci_text, fault_rows, md_table, mdf_text
from .plots import magnitude_unit

__all__ = ["variant_overview"]


def variant_overview(run, sensors, metrics: pd.DataFrame, mdf: pd.DataFrame) -> list[str]:
    """A table, one row per loop variant and design (empty when the sweep has one variant)."""
    d, spec = run.decided, run.spec
    names = list(pd.unique(d["variant"]))
    if len(names) < 2:
        return []
    fa = metrics[
        (metrics["metric"] == "false_alarm_rate")
        & (metrics["fault_sensor"] < 0)
        & (metrics["threshold_scale"] == 1.0)
    ]
    ft = sorted(d.loc[d["fault_sensor"] >= 0, "fault_type"].unique())
    ft = ft[0] if ft else None
    designs = list(pd.unique(d["design"])) if "design" in d else [None]
    rows = []
    for v in names:
        for dn in designs:

            def mine(t, dn=dn):
                return t[t["design"] == dn] if dn is not None and "design" in fa else t

            row = ({"design": dn} if len(designs) > 1 else {}) | {
                "variant": v,
                "thresholds tuned on": getattr(spec, "tune_variant", None) or v,
            }
            f = mine(fa)
            f = f[f["variant"] == v].sort_values("onset")
            if len(f):
                r = f.iloc[0]
                row["fault-free flights with a false alarm"] = (
                    f"{int(r['count'])}/{int(r['n'])} = {ci_text(r['value'], r['lo'], r['hi'])}"
                )
            fl = mine(d)
            fl = fl[(fl["variant"] == v) & (fl["fault_sensor"] >= 0) & (fl["status"] == "ok")]
            row["faulty flights pre-alarmed"] = (
                f"{100 * fl['pre_alarmed'].mean():.1f} %" if len(fl) else "n/a"
            )
            mm = mine(mdf) if len(mdf) else mdf
            for k, s in fault_rows(sensors, mm):
                m = (
                    mm[
                        (mm["variant"] == v)
                        & (mm["fault_sensor"] == k)
                        & (mm["fault_type"] == ft)
                        & (mm["sign"] > 0)
                    ]
                    if len(mm) and ft
                    else mdf.iloc[0:0]
                )
                # m has rows only with a fault type (ft)
                row[f"MDF {s}"] = mdf_text(m.iloc[0], magnitude_unit(s, ft)) if len(m) and ft else "n/a"
            rows.append(row)
    return [
        "Per loop variant and design (same faults and seeds; MDF: minimum detectable "
        f'{ft} fault at detection probability {spec.detection_target:g}, bootstrap interval; "no usable cells": '
        "too few evaluable flights — diverged or pre-alarmed — in every cell):\n",
        md_table(pd.DataFrame(rows)) + "\n",
    ] + (
        [
            f"The thresholds of every variant were tuned on `{spec.tune_variant}`: a variant with more false alarms has "
            "its MDF over the flights that were not pre-alarmed, at its higher false-alarm rate, so it is not a "
            "detection capability at the target rate — for that, re-tune each variant (e.g. "
            "`sweeps/robustness_retuned.toml`) and compare the MDFs there.\n"
        ]
        if getattr(spec, "tune_variant", None)
        else []
    )
