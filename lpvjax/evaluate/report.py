"""Sweep outputs: results.parquet, summary.csv, figures (PNG + PDF) and a self-contained report.md.

Every file is written atomically and only after all points have finished,
so a failing or interrupted run never leaves a half-written report over a
good one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

import json

import matplotlib.pyplot as plt

from ..io import atomic_write_table, atomic_write_text, to_json, versions
from . import metrics as M
from . import plots
from .attribution import attribution_text, variant_summary
from .mdf import minimum_detectable
from .points import CELL_KEYS, Point, fault_free, point_scenario
from .roc import FREE_KEYS, roc_tables, same_value

__all__ = ["write_sweep_outputs", "md_table"]

VARIANT = ["design", "onset", "persistence", "disturbance", "threshold_scale", "variant"]
def md_table(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    """A GitHub-markdown table (no extra dependency)."""
    def fmt(x):
        if isinstance(x, (float, np.floating)):
            return "" if math.isnan(x) else format(float(x), floatfmt)
        return str(x)

    cols = [str(c) for c in df.columns]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        out.append("| " + " | ".join(fmt(x) for x in r.tolist()) + " |")
    return "\n".join(out)


def _ci(v, lo, hi, pct=True):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if pct:
        return f"{100 * v:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
    return f"{v:.3g} [{lo:.3g}, {hi:.3g}]"


def min_valid(n: int) -> int:
    """Fewest valid (status ok) realizations a cell needs before its rates are trusted in the report:
    half of the realizations per point, and at least 10."""
    return max(10, int(math.ceil(0.5 * n)))


def _valid_counts(metrics: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame:
    """Per cell: ``n_total``, ``n_valid``, ``n_diverged``, ``n_nonfinite`` (ints)."""
    w = M.wide(metrics, list(keys), ["n_total", "n_valid", "n_diverged", "n_nonfinite"])
    for c in ("n_total", "n_valid", "n_diverged", "n_nonfinite"):
        w[c] = w[c].fillna(0).astype(int) if c in w else 0
    return w[list(keys) + ["n_total", "n_valid", "n_diverged", "n_nonfinite"]]


def _flag(n_valid: int, n_total: int, need: int) -> str:
    if n_valid >= n_total:
        return ""
    if n_valid == 0:
        return f"all {n_total} diverged/non-finite"
    mark = " ⚠ too few valid" if n_valid < need else ""
    return f"{n_valid}/{n_total} valid{mark}"


def _variants(metrics: pd.DataFrame) -> list[dict]:
    var = metrics[metrics["fault_sensor"] >= 0][VARIANT].drop_duplicates()
    return [dict(zip(VARIANT, r)) for r in var.itertuples(index=False)]


def _vlabel(v: dict, varying: Sequence[str]) -> str:
    parts = []
    for k in varying:
        x = v[k]
        if isinstance(x, float) and math.isnan(x):
            x = "default"
        parts.append(f"{k}={x:g}" if isinstance(x, float) else f"{k}={x}")
    return ", ".join(parts) or "all"


def _select(df: pd.DataFrame, v: dict, keys=VARIANT) -> pd.DataFrame:
    sel = np.ones(len(df), bool)
    for k in keys:
        sel &= same_value(df[k], v[k]).to_numpy()
    return df.loc[sel]


def write_sweep_outputs(run: Any, sensors: Sequence[str]) -> list[Path]:
    """Write every sweep output for a finished :class:`lpvjax.evaluate.sweep.SweepRun`."""
    out, spec, decided, metrics = run.out, run.spec, run.decided, run.metrics
    figdir = out / "figures"
    files: list[Path] = []
    curves, aucs = roc_tables(decided)
    results = pd.concat([metrics, aucs], ignore_index=True) if len(aucs) else metrics
    hashes = decided[CELL_KEYS + ["point_hash"]].drop_duplicates(subset=CELL_KEYS)
    results = results.merge(hashes, on=CELL_KEYS, how="left")
    atomic_write_table(out / "results.parquet", results)
    summary = M.wide(results, CELL_KEYS, ["n_total", "n_valid", "n_diverged", "n_nonfinite", "detection_rate",
                                          "false_alarm_rate", "false_alarm_per_hour", "isolation_accuracy",
                                          "unknown_rate", "delay_median", "delay_p90", "auc"])
    atomic_write_table(out / "summary.csv", summary)
    conf = M.confusion(decided, by=["design", "fault_type", "magnitude", "persistence", "disturbance",
                                    "threshold_scale", "onset", "variant"], n_sensors=len(sensors))
    atomic_write_table(out / "confusion.csv", conf)
    det_cells = metrics[metrics["metric"] == "detection_rate"].rename(columns={"count": "detected"})
    mdf = minimum_detectable(det_cells, spec.detection_target,
                                 by=["design", "fault_type", "fault_sensor", "onset", "persistence", "disturbance",
                                     "threshold_scale", "variant"], level=spec.level, method=spec.method)
    if len(mdf):
        mdf.insert(3, "sensor", [sensors[int(k)] for k in mdf["fault_sensor"]])
    atomic_write_table(out / "mdf.csv", mdf)
    claims = M.claims(metrics, CELL_KEYS, spec.detection_target, spec.far if spec.threshold_file is None else None,
                      spec.level, spec.method)
    atomic_write_table(out / "claims.csv", claims)
    files += [out / f for f in ("results.parquet", "summary.csv", "confusion.csv", "mdf.csv", "claims.csv")]

    variants = _variants(metrics)
    varying = [k for k in VARIANT if len({str(v[k]) for v in variants}) > 1]
    ftypes = sorted(metrics.loc[metrics["fault_sensor"] >= 0, "fault_type"].unique())
    figs: list[tuple[str, str]] = []
    p = len(sensors)
    ncol = min(p, 2)
    nrow = int(math.ceil(p / ncol))
    for ft in ftypes:
        fig, axs = plt.subplots(nrow, ncol, figsize=(5 * ncol, 3.4 * nrow), squeeze=False)
        for k in range(p):
            ax = axs.flat[k]
            for v in variants:
                m = _select(metrics[(metrics["fault_type"] == ft) & (metrics["fault_sensor"] == k)], v)
                if m.empty:
                    continue
                m = m.assign(variant=_vlabel(v, varying))
                plots.plot_detection_vs_magnitude(m, ax=ax, group="variant", target=None, min_n=min_valid(spec.n))
            ax.axhline(spec.detection_target, color="k", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_title(f"{ft} fault on {sensors[k]}")
        for ax in list(axs.flat)[p:]:
            ax.set_visible(False)
        fig.tight_layout()
        files += plots.save_figure(fig, figdir / f"detection_{ft}")
        figs.append((f"Detection rate vs magnitude, {ft} faults, every sensor ({spec.level:.0%} {spec.method} "
                     f"bands over the valid realizations; dotted: target {spec.detection_target:g}; red x: no valid "
                     f"realization, every flight diverged; open circle: fewer than {min_valid(spec.n)} valid)",
                     f"figures/detection_{ft}.png"))

        fig, ax = plt.subplots(figsize=(6, 4))
        dd = decided[(decided["fault_type"] == ft)]
        plots.plot_delay_distributions(dd, ax=ax, names=sensors)
        ax.set_title(f"detection delay, {ft} faults (all magnitudes; whiskers 5-95 %)")
        files += plots.save_figure(fig, figdir / f"delay_{ft}")
        figs.append((f"Detection-delay distributions, {ft} faults", f"figures/delay_{ft}.png"))

        fig, ax = plt.subplots(figsize=(6, 4.5))
        cw = M.confusion_wide(conf[conf["fault_type"].isin([ft, "none"])], labels=sensors)
        plots.plot_confusion(cw, ax=ax)
        ax.set_title(f"isolation, {ft} faults (counts; colour: row fraction)")
        files += plots.save_figure(fig, figdir / f"confusion_{ft}")
        figs.append((f"Confusion matrix (true fault × decision), {ft} faults, all magnitudes",
                     f"figures/confusion_{ft}.png"))

        if len(curves):
            fig, axs = plt.subplots(nrow, ncol, figsize=(5 * ncol, 3.6 * nrow), squeeze=False)
            a_ex = aucs[aucs["metric"] == "auc"] if len(aucs) else aucs
            v0 = variants[0]
            for k in range(p):
                ax = axs.flat[k]
                cs, au = {}, {}
                for mag in sorted(curves.loc[(curves["fault_type"] == ft) & (curves["fault_sensor"] == k),
                                             "magnitude"].unique()):
                    c = _select(curves[(curves["fault_type"] == ft) & (curves["fault_sensor"] == k)
                                       & (curves["magnitude"] == mag) & (curves["source"] == "exact")], v0)
                    a = _select(a_ex[(a_ex["fault_type"] == ft) & (a_ex["fault_sensor"] == k)
                                     & (a_ex["magnitude"] == mag)], v0)
                    if len(c):
                        lab = f"|m|={abs(mag):g}"
                        cs[lab] = c
                        au[lab] = float(a["value"].iloc[0]) if len(a) else math.nan
                plots.plot_roc(cs, ax=ax, aucs=au)
                ax.set_xscale("symlog", linthresh=1e-3)
                ax.set_xlim(0.0, 1.0)
                ax.set_title(f"ROC, {ft} on {sensors[k]}")
            for ax in list(axs.flat)[p:]:
                ax.set_visible(False)
            fig.tight_layout()
            files += plots.save_figure(fig, figdir / f"roc_{ft}")
            figs.append((f"ROC curves (exact, threshold scale swept), {ft} faults, "
                         f"{_vlabel(v0, varying)}. Positives: faulty flights' peak over [onset, T]; negatives: the "
                         "fault-free twin's peak over the same window [onset, T] (same seeds, split at the same "
                         "onset), so a fault too small to matter gives AUC ≈ 0.5", f"figures/roc_{ft}.png"))

    calib = []
    for key, th in run.thresholds.items():
        val = th.get("validation")
        if val:
            calib.append({"label": f"{key} held-out", "target": val["target"], "far": val["far"],
                          "lo": val["lo"], "hi": val["hi"]})
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    if spec.threshold_file is None:
        # twins at different onsets are the same flights (common seeds): one calibration point each
        for _, r in fa.drop_duplicates(subset=["design", "persistence", "disturbance", "threshold_scale", "variant"]).iterrows():
            if r["threshold_scale"] == 1.0:
                calib.append({"label": f"sweep fault-free ({r['design']}, persistence {r['persistence']})",
                              "target": spec.far, "far": r["value"], "lo": r["lo"], "hi": r["hi"]})
    if calib:
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        plots.plot_far_calibration(pd.DataFrame(calib), ax=ax)
        files += plots.save_figure(fig, figdir / "far_calibration")
        figs.append(("False-alarm calibration: per-flight target vs achieved (held-out and sweep fault-free "
                     "flights)", "figures/far_calibration.png"))
    tracked = list(next(iter(run.designs.values())).tracked)
    if tracked:
        fig, axs = plt.subplots(1, len(tracked), figsize=(3.2 * len(tracked), 3.6), squeeze=False)
        for ax, s in zip(axs.flat, tracked):
            plots.plot_tracking_errors(decided, s, ax=ax, names=sensors)
            ax.set_title(f"{s} RMSE")
            ax.tick_params(axis="x", labelrotation=45)
        fig.tight_layout()
        files += plots.save_figure(fig, figdir / "tracking")
        figs.append(("Tracking-error (RMSE) distributions: fault-free (whole evaluated flight) vs each faulty "
                     "sensor (post-onset, all magnitudes)", "figures/tracking.png"))

    text = _report_md(run, sensors, metrics, mdf, claims, aucs, figs)
    atomic_write_text(out / "report.md", text)
    files.append(out / "report.md")
    return files


def _report_md(run, sensors, metrics, mdf, claims, aucs, figs) -> str:
    spec = run.spec
    L: list[str] = []
    L.append(f"# Sweep report: {spec.name}\n")
    if spec.description:
        L.append(spec.description + "\n")
    L.append(f"{run.ran} points simulated, {run.skipped} reused from `points/`; wall time "
             f"{run.wall_seconds:.0f} s. {spec.n} realizations per point (seed {spec.seed}, the same for every "
             f"point: common random numbers). Intervals: {spec.level:.0%} {spec.method} for rates, bootstrap "
             f"for delays and tracking errors.\n")
    L += _key_results(run, sensors, metrics, mdf)
    L.append("## Designs\n")
    for name, d in run.designs.items():
        meta = d.meta
        bank = ", ".join(f"without {b['excluded']}: {b['gamma']:.4g}" for b in meta.get("bank", []))
        L.append(f"- **{name}** (`{str(getattr(d, 'hash', ''))[:16]}`): observer γ = {meta.get('gamma', math.nan):.4g}, "
                 f"controller γ_c = {meta.get('gamma_c', math.nan):.4g}; bank γ: {bank}")
    L.append("")
    L.append("## Thresholds\n")
    for key, th in run.thresholds.items():
        thr = ", ".join(f"{sensors[i]}: {t:.4g}" for i, t in enumerate(th["thresholds"]))
        L.append(f"- {key}: {thr} (persistence {th.get('persistence')}, target FAR {th.get('far_target')} per flight "
                 f"{th.get('far_guarantee', 'on average')}, correction {th.get('correction')}, tuned on "
                 f"n = {th.get('n')}, seed {th.get('seed')})")
        val = th.get("validation")
        if val:
            if "verdict" in val and "upper" in val:
                verdict = (f"verdict **{val['verdict']}** (one-sided {val['level']:.0%} upper bound "
                           f"{val['upper']:.3g} vs target {val['target']:g})")
            else:
                verdict = "target inside the interval" if val["contains_target"] else "**target outside the interval**"
            L.append(f"  - held-out validation: {val['false_alarms']}/{val['n']} flights with a false alarm = "
                     f"{_ci(val['far'], val['lo'], val['hi'])} — {verdict}")
    L.append("")
    if run.decided["variant"].nunique() > 1:
        summ = variant_summary(run.decided, sensors, spec.level)
        desc = {k: v.get("description", "") for k, v in spec.variants.items()}
        L.append("## Attribution of loop variants\n")
        L.append("Each variant flies the same faults and seeds with one mechanism of the loop changed (its own "
                 "thresholds, tuned to the same false-alarm target). `floor_<s>`: median fault-free persistent peak "
                 "of the residual without sensor s (sensor units); `isolation`: correctly isolated / evaluable faulty "
                 "flights over every faulty cell of the variant (primary rule; a miss counts against it), then per "
                 "|magnitude|.\n")
        L.append(md_table(summ) + "\n")
        L.append(attribution_text(summ, desc) + "\n")
        for k, v in desc.items():
            if v:
                L.append(f"- `{k}`: {v}")
        L.append("")
    det = metrics[metrics["metric"] == "detection_rate"]
    variants = _variants(metrics)
    varying = [k for k in VARIANT if len({str(v[k]) for v in variants}) > 1]
    need = min_valid(spec.n)
    counts = _valid_counts(metrics, CELL_KEYS)
    cidx = {tuple("nan" if isinstance(x, float) and math.isnan(x) else x for x in r[:len(CELL_KEYS)]): r
            for r in counts.itertuples(index=False, name=None)}

    def cnt_of(r) -> dict:
        k = tuple("nan" if isinstance(r[c], float) and math.isnan(r[c]) else r[c] for c in CELL_KEYS)
        row = cidx.get(k)
        if row is None:
            return {"n_total": 0, "n_valid": 0, "n_diverged": 0, "n_nonfinite": 0}
        return dict(zip(["n_total", "n_valid", "n_diverged", "n_nonfinite"], row[len(CELL_KEYS):]))

    L.append("## Detection rate per sensor and magnitude\n")
    L.append(f"Rates are over the valid (status ok) realizations; a cell where flights diverged says how many "
             f"were valid, and ⚠ marks fewer than {need} valid realizations (half of n, at least 10): treat its "
             "rate as unreliable. Diverged flights are neither detections nor misses.\n")
    for ft in sorted(det["fault_type"].unique()):
        for v in variants:
            d = _select(det[det["fault_type"] == ft], v)
            if d.empty:
                continue
            L.append(f"**{ft}** faults, {_vlabel(v, varying)}:\n")
            piv = {}
            for _, r in d.iterrows():
                c = cnt_of(r)
                fl = _flag(c["n_valid"], c["n_total"], need)
                txt = "–" if c["n_valid"] == 0 else _ci(r["value"], r["lo"], r["hi"])
                piv.setdefault(abs(r["magnitude"]), {})[sensors[int(r["fault_sensor"])]] = \
                    txt + (f" ({fl})" if fl else "")
            tab = pd.DataFrame([{"|magnitude|": m} | piv[m] for m in sorted(piv)])
            L.append(md_table(tab) + "\n")
    if len(mdf):
        L.append(f"## Minimum detectable fault (detection rate ≥ {spec.detection_target:g})\n")
        L.append("`mdf`: smallest grid magnitude from which the observed rate stays ≥ target; `mdf_lo`/`mdf_hi`: "
                 "the same using the interval's upper/lower bound (the MDF's interval on the grid). Empty: not "
                 "reached on the grid.\n")
        mdf = mdf.copy()
        notes = []
        for _, r in mdf.iterrows():
            sel = det[(det["fault_type"] == r["fault_type"]) & (det["fault_sensor"] == r["fault_sensor"])]
            sel = _select(sel, {k: r[k] for k in VARIANT if k in r}, [k for k in VARIANT if k in r])
            bad = []
            for _, c in sel.sort_values("magnitude").iterrows():
                cc = cnt_of(c)
                if cc["n_valid"] < need:
                    bad.append(f"{abs(c['magnitude']):g} ({cc['n_valid']}/{cc['n_total']} valid)")
            notes.append(("too few valid realizations at " + ", ".join(bad)) if bad else "")
        mdf["note"] = notes
        L.append("A magnitude with no valid realization never counts as reaching the target; one with too few "
                 "is listed in `note` (its rate, and an MDF resting on it, is unreliable).\n")
        cols = ["fault_type", "sensor"] + [k for k in varying] + ["mdf", "mdf_lo", "mdf_hi", "max_magnitude", "note"]
        L.append(md_table(mdf[cols]) + "\n")
    L.append("## False alarms, isolation, delays (per cell)\n")
    L.append("False alarms of a faulty cell are counted over its pre-onset window [eval_start, onset) only; the "
             "per-flight target applies to the fault-free row. `isolation_accuracy`: correct / detected; "
             "`unknown_rate`: signature matching no (or several) incidence columns / detected.\n")
    names = ["false_alarm_rate", "false_alarm_per_hour", "isolation_accuracy", "unknown_rate", "delay_median",
             "delay_p90", "n_total", "n_valid", "n_diverged", "n_nonfinite"]
    w = M.wide(pd.concat([metrics, aucs], ignore_index=True) if len(aucs) else metrics,
               ["fault_type", "fault_sensor", "magnitude"] + varying, names + ["auc"])
    w.insert(2, "sensor", ["fault-free" if k < 0 else sensors[int(k)] for k in w["fault_sensor"]])
    show = ["fault_type", "sensor", "magnitude"] + varying
    tab = w[show].copy()
    for nm in ("false_alarm_rate", "isolation_accuracy", "unknown_rate"):
        if nm in w:
            tab[nm] = [_ci(a, b, c) for a, b, c in zip(w[nm], w.get(f"{nm}_lo", w[nm]), w.get(f"{nm}_hi", w[nm]))]
    if "false_alarm_per_hour" in w:
        tab["FA per hour"] = w["false_alarm_per_hour"]
    for nm in ("delay_median", "delay_p90"):
        if nm in w:
            tab[nm + " (s)"] = [_ci(a, b, c, pct=False) for a, b, c in zip(w[nm], w[f"{nm}_lo"], w[f"{nm}_hi"])]
    if "auc" in w:
        tab["AUC"] = w["auc"]
    tab["valid/total"] = [f"{int(a)}/{int(b)}" + (" ⚠" if a < need else "")
                          for a, b in zip(w["n_valid"].fillna(0), w["n_total"].fillna(0))]
    tab["diverged"] = w["n_diverged"].fillna(0).astype(int)
    tab["nonfinite"] = w["n_nonfinite"].fillna(0).astype(int)
    L.append(md_table(tab) + "\n")
    if len(claims):
        bad = claims[claims["verdict"] == "too few realizations"]
        L.append("## Claims and sample size\n")
        L.append(f"{(claims['verdict'] == 'supported').sum()} claims supported, "
                 f"{(claims['verdict'] == 'refuted').sum()} refuted, {len(bad)} cells with too few realizations "
                 "for their claim (interval straddles the target).\n")
        if len(bad):
            b = bad.copy()
            b.insert(0, "sensor", ["fault-free" if k < 0 else sensors[int(k)] for k in b["fault_sensor"]])
            L.append(md_table(b[["sensor", "fault_type", "magnitude", "claim", "estimate", "lo", "hi", "n",
                                 "n_needed"]]) + "\n")
    L.append("## Figures\n")
    for cap, path in figs:
        L.append(f"![{cap}]({path})\n\n*{cap}* (also as PDF)\n")
    L.append("## Configuration\n")
    L.append(f"Spec: `{spec.source}`\n")
    L.append("```toml\n" + (spec.text.strip() or "# (built from a dictionary)") + "\n```\n")
    L.append("Designs used: " + "; ".join(f"{n} = `{spec.designs[i] if i < len(spec.designs) and spec.designs[i] else './design if present, else OUT/design (synthesized once)'}` "
                                          f"(hash `{getattr(d, 'hash', '')}`)" for i, (n, d) in enumerate(run.designs.items())) + "\n")
    try:
        base = point_scenario(fault_free(Point()), spec.scenario).to_dict()
        base.pop("faults", None)
        base.pop("name", None)
        L.append("Effective base scenario of every point (built-in `fault-free` with `[scenario]` applied; each "
                 "point adds its fault and disturbance). Decisions: persistence per cell (grid default 1), "
                 f"isolation window {spec.window:g} s:\n")
        L.append("```text\n" + "\n".join(f"{k}: {json.dumps(v)}" for k, v in sorted(base.items())) + "\n```\n")
    except Exception as exc:  # the report never fails on this
        L.append(f"(effective scenario unavailable: {exc})\n")
    L.append("Resolved:\n")
    L.append("```json\n" + to_json(spec.config()).strip() + "\n```\n")
    L.append("Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()) + "\n")
    L.append("Files: `results.parquet` (tidy: cell × metric with bounds), `summary.csv`, `confusion.csv`, "
             "`mdf.csv`, `claims.csv`, `points/` (per-realization decisions), `figures/` (PNG and PDF).\n")
    return "\n".join(L)


def _key_results(run, sensors, metrics, mdf) -> list[str]:
    """The headline numbers, first thing in the report."""
    spec = run.spec
    need = min_valid(spec.n)
    L = ["## Key results\n"]
    for key, th in run.thresholds.items():
        thr = ", ".join(f"{sensors[i]} {t:.3g}" for i, t in enumerate(th["thresholds"]))
        line = f"- Thresholds ({key}): {thr}"
        val = th.get("validation")
        if val:
            verdict = f", verdict {val['verdict']}" if "verdict" in val else ""
            line += (f"; held-out false alarms {val['false_alarms']}/{val['n']} = {_ci(val['far'], val['lo'], val['hi'])} "
                     f"per flight (target {100 * val['target']:g} %{verdict})")
        L.append(line)
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    for _, r in fa.iterrows():
        L.append(f"- Sweep fault-free flights ({r['design']}, persistence {r['persistence']}, threshold scale "
                 f"{r['threshold_scale']:g}): false alarms {int(r['count'])}/{int(r['n'])} = "
                 f"{_ci(r['value'], r['lo'], r['hi'])}")
    det = metrics[(metrics["metric"] == "detection_rate") & (metrics["fault_sensor"] >= 0)]
    iso = metrics[(metrics["metric"] == "isolation_accuracy") & (metrics["fault_sensor"] >= 0)]
    tot = metrics[metrics["metric"].isin(["n_total", "n_valid", "n_diverged", "n_nonfinite"])
                  & (metrics["fault_sensor"] >= 0)]
    for ft in sorted(det["fault_type"].unique()):
        for k, name in enumerate(sensors):
            parts = []
            m = mdf[(mdf["fault_type"] == ft) & (mdf["fault_sensor"] == k)] if len(mdf) else mdf
            if len(m):
                r = m.iloc[0]
                v = r["mdf"]
                parts.append(f"minimum detectable |m| (rate ≥ {spec.detection_target:g}) "
                             + ("not reached on the grid" if math.isnan(v) else f"{v:g}")
                             + (" (a variant)" if len(m) > 1 else ""))
            t = tot[(tot["fault_type"] == ft) & (tot["fault_sensor"] == k)]
            ndiv = int(t.loc[t["metric"] == "n_diverged", "value"].sum())
            nnf = int(t.loc[t["metric"] == "n_nonfinite", "value"].sum())
            ntot = int(t.loc[t["metric"] == "n_total", "value"].sum())
            valid = t[t["metric"] == "n_valid"]
            i = iso[(iso["fault_type"] == ft) & (iso["fault_sensor"] == k) & (iso["n"] > 0)]
            if len(i):
                good = valid[valid["value"] >= need]["magnitude"].abs()
                i = i[i["magnitude"].abs().isin(good)] if len(good) else i.iloc[0:0]
            if len(i):
                r = i.loc[i["magnitude"].abs().idxmax()]
                parts.append(f"isolation accuracy at |m| = {abs(r['magnitude']):g}: {_ci(r['value'], r['lo'], r['hi'])} "
                             f"of {int(r['n'])} detected")
            parts.append(f"diverged {ndiv}/{ntot}" + (f", non-finite {nnf}" if nnf else ""))
            bad = valid[valid["value"] < need]["magnitude"].abs().sort_values()
            if len(bad):
                parts.append(f"too few valid realizations at |m| = {', '.join(f'{x:g}' for x in bad)}")
            L.append(f"- **{ft} on {name}**: " + "; ".join(parts))
    L.append("")
    return L
