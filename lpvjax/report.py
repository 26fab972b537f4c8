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

from . import decisions as dec
from . import metrics as M
from .io import atomic_write_table, atomic_write_text, to_json, versions

__all__ = ["roc_tables", "write_sweep_outputs", "md_table"]

VARIANT = ["design", "onset", "persistence", "disturbance", "threshold_scale"]
FREE_KEYS = ["design", "persistence", "disturbance", "threshold_scale"]


def _same(a: pd.Series, b) -> pd.Series:
    # equality that treats NaN == NaN (disturbance NaN means "scenario default")
    if isinstance(b, float) and math.isnan(b):
        return a.isna()
    return a == b


def roc_tables(decided: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """ROC curves and AUCs per faulty cell against its fault-free counterpart.

    Returns
    -------
    curves : DataFrame
        ``*CELL_KEYS, source ("exact"|"grid"), fpr, tpr``.
    aucs : DataFrame
        Tidy metric rows ``auc`` (exact, from the normalised scores) and
        ``auc_grid`` (trapezoid over the recorded threshold columns).
    """
    from .sweep import CELL_KEYS

    v = decided[decided["status"] == "ok"]
    free = v[v["fault_sensor"] < 0]
    faulty = v[v["fault_sensor"] >= 0]
    jcols = sorted((c for c in v.columns if c.startswith("fa_c")), key=lambda c: int(c[4:]))
    curves, rows = [], []
    for key, g in faulty.groupby(CELL_KEYS, sort=True, dropna=False):
        kd = dict(zip(CELL_KEYS, key))
        sel = np.ones(len(free), bool)
        for k in FREE_KEYS:
            sel &= _same(free[k], kd[k]).to_numpy()
        f0 = free.loc[sel]
        if f0.empty:
            continue
        c, auc = dec.roc_from_scores(f0["score_pre"], g["score_post"])
        curves.append(c[["fpr", "tpr"]].assign(source="exact", **kd))
        rows.append(kd | {"metric": "auc", "value": auc, "lo": math.nan, "hi": math.nan,
                          "count": math.nan, "n": float(len(g) + len(f0))})
        if jcols:
            cg, ag = dec.roc_from_alarms(f0[jcols].to_numpy(bool), g[[f"det_c{c[4:]}" for c in jcols]].to_numpy(bool))
            curves.append(cg[["fpr", "tpr"]].assign(source="grid", **kd))
            rows.append(kd | {"metric": "auc_grid", "value": ag, "lo": math.nan, "hi": math.nan,
                              "count": math.nan, "n": float(len(g) + len(f0))})
    cv = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(columns=CELL_KEYS + ["source", "fpr", "tpr"])
    return cv, pd.DataFrame(rows)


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
        sel &= _same(df[k], v[k]).to_numpy()
    return df.loc[sel]


def write_sweep_outputs(run: Any, sensors: Sequence[str]) -> list[Path]:
    """Write every sweep output for a finished :class:`lpvjax.sweep.SweepRun`."""
    import matplotlib.pyplot as plt

    from . import plots
    from .sweep import CELL_KEYS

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
                                    "threshold_scale", "onset"], n_sensors=len(sensors))
    atomic_write_table(out / "confusion.csv", conf)
    det_cells = metrics[metrics["metric"] == "detection_rate"].rename(columns={"count": "detected"})
    mdf = dec.minimum_detectable(det_cells, spec.detection_target,
                                 by=["design", "fault_type", "fault_sensor", "onset", "persistence", "disturbance",
                                     "threshold_scale"], level=spec.level, method=spec.method)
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
                plots.plot_detection_vs_magnitude(m, ax=ax, group="variant", target=None)
            ax.axhline(spec.detection_target, color="k", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_title(f"{ft} fault on {sensors[k]}")
        for ax in list(axs.flat)[p:]:
            ax.set_visible(False)
        fig.tight_layout()
        files += plots.save_figure(fig, figdir / f"detection_{ft}")
        figs.append((f"Detection rate vs magnitude, {ft} faults ({spec.level:.0%} {spec.method} bands; "
                     f"dotted: target {spec.detection_target:g})", f"figures/detection_{ft}.png"))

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
                ax.set_title(f"ROC, {ft} on {sensors[k]}")
            for ax in list(axs.flat)[p:]:
                ax.set_visible(False)
            fig.tight_layout()
            files += plots.save_figure(fig, figdir / f"roc_{ft}")
            figs.append((f"ROC curves (exact, threshold scale swept), {ft} faults, "
                         f"{_vlabel(v0, varying)}", f"figures/roc_{ft}.png"))

    calib = []
    for key, th in run.thresholds.items():
        val = th.get("validation")
        if val:
            calib.append({"label": f"{key} held-out", "target": val["target"], "far": val["far"],
                          "lo": val["lo"], "hi": val["hi"]})
    fa = metrics[(metrics["metric"] == "false_alarm_rate") & (metrics["fault_sensor"] < 0)]
    if spec.threshold_file is None:
        for _, r in fa.iterrows():
            if r["threshold_scale"] == 1.0:
                calib.append({"label": f"sweep fault-free ({r['design']}, persistence {r['persistence']})",
                              "target": spec.far, "far": r["value"], "lo": r["lo"], "hi": r["hi"]})
    if calib:
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        plots.plot_far_calibration(pd.DataFrame(calib), ax=ax)
        files += plots.save_figure(fig, figdir / "far_calibration")
        figs.append(("False-alarm calibration: per-flight target vs achieved (held-out and sweep fault-free "
                     "flights)", "figures/far_calibration.png"))
    tracked = M.tracked_names(decided)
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
        L.append(f"- {key}: {thr} (persistence {th.get('persistence')}, target FAR {th.get('far_target')} per flight, "
                 f"correction {th.get('correction')}, tuned on n = {th.get('n')}, seed {th.get('seed')})")
        val = th.get("validation")
        if val:
            verdict = "target inside the interval" if val["contains_target"] else "**target outside the interval**"
            L.append(f"  - held-out validation: {val['false_alarms']}/{val['n']} flights with a false alarm = "
                     f"{_ci(val['far'], val['lo'], val['hi'])} — {verdict}")
    L.append("")
    det = metrics[metrics["metric"] == "detection_rate"]
    variants = _variants(metrics)
    varying = [k for k in VARIANT if len({str(v[k]) for v in variants}) > 1]
    L.append("## Detection rate per sensor and magnitude\n")
    for ft in sorted(det["fault_type"].unique()):
        for v in variants:
            d = _select(det[det["fault_type"] == ft], v)
            if d.empty:
                continue
            L.append(f"**{ft}** faults, {_vlabel(v, varying)}:\n")
            piv = {}
            for _, r in d.iterrows():
                piv.setdefault(abs(r["magnitude"]), {})[sensors[int(r["fault_sensor"])]] = \
                    _ci(r["value"], r["lo"], r["hi"])
            tab = pd.DataFrame([{"|magnitude|": m} | piv[m] for m in sorted(piv)])
            L.append(md_table(tab) + "\n")
    if len(mdf):
        L.append(f"## Minimum detectable fault (detection rate ≥ {spec.detection_target:g})\n")
        L.append("`mdf`: smallest grid magnitude from which the observed rate stays ≥ target; `mdf_lo`/`mdf_hi`: "
                 "the same using the interval's upper/lower bound (the MDF's interval on the grid). Empty: not "
                 "reached on the grid.\n")
        cols = ["fault_type", "sensor"] + [k for k in varying] + ["mdf", "mdf_lo", "mdf_hi", "max_magnitude"]
        L.append(md_table(mdf[cols]) + "\n")
    L.append("## False alarms, isolation, delays (per cell)\n")
    names = ["false_alarm_rate", "false_alarm_per_hour", "isolation_accuracy", "unknown_rate", "delay_median",
             "delay_p90", "n_diverged", "n_nonfinite"]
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
    tab["diverged+nonfinite"] = (w.get("n_diverged", 0) + w.get("n_nonfinite", 0)).astype(int)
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
    L.append("Resolved:\n")
    L.append("```json\n" + to_json(spec.config()).strip() + "\n```\n")
    L.append("Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()) + "\n")
    L.append("Files: `results.parquet` (tidy: cell × metric with bounds), `summary.csv`, `confusion.csv`, "
             "`mdf.csv`, `claims.csv`, `points/` (per-realization decisions), `figures/` (PNG and PDF).\n")
    return "\n".join(L)
