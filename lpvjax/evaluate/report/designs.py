"""The report section "Which design isolates best at the tuned FAR": designs of one sweep on the same flights.

Only for a sweep with more than one design (feasible or not).  Every design flies the same seeds, so its
disturbances, faults and onsets are common random numbers, and its thresholds were tuned to the same
false-alarm target on the same fault-free tuning flights.  The section gives per design its key parameters,
γ and γ_c, the held-out and the sweep's false-alarm rate, the end-to-end rates over every faulty flight, the
minimum detectable fault per sensor, the detection and correct-isolation rate at each magnitude, and paired
comparisons against the first (reference) design (exact McNemar on the same flights).  It also writes
``designs.csv`` (one row per design) and ``design_pairs.csv`` (the paired tests per cell).

**End-to-end outcomes** (the ranking and the paired tests): a faulty flight counts as detected / correctly
isolated only when it is valid, not pre-alarmed, detected (and isolated to its sensor, primary rule); a
diverged or pre-alarmed flight counts as neither, so a design cannot gain by losing flights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ...sim.faults import target_name
from .. import stats
from ..decisions.pairs import pair_flights
from ..sweep.designs import changed_fields
from .common import ci_text, md_table, min_valid
from .plots import magnitude_unit

__all__ = ["design_section", "insert_section", "KEY_PARAMS"]

#: The DesignConfig fields shown as columns (label, field); other changed fields go to "other changes".
KEY_PARAMS = (
    ("decay β", "decay"),
    ("disk", "disk"),
    ("W", "weighting"),
    ("α", "alpha"),
    ("r_c", "ctrl_radius"),
    ("yaw disk", "yaw_disk"),
)
_CONTEXT = ["onset", "persistence", "disturbance", "variant"]
_NO_EXACT_LIMIT = 10**9  # McNemar: the exact binomial for any number of discordant pairs


def insert_section(text: str, lines: Sequence[str]) -> str:
    """``text`` (report.md) with the section inserted before its "## Designs" heading (else appended)."""
    if not lines:
        return text
    block = "\n".join(lines).rstrip("\n") + "\n\n"
    at = text.find("\n## Designs\n")
    return text + "\n" + block if at < 0 else text[: at + 1] + block + text[at + 1 :]


def _fmt(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} {_fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def _outcomes(f: pd.DataFrame) -> pd.DataFrame:
    ok = (f["status"] == "ok").to_numpy()
    pre = f["pre_alarmed"].astype(bool).to_numpy() if "pre_alarmed" in f else np.zeros(len(f), bool)
    det = ok & ~pre & f["detected"].astype(bool).to_numpy()
    right = f["isolated"].to_numpy() == f["fault_sensor"].to_numpy()
    return f.assign(_eval=ok & ~pre, _det=det, _correct=det & right, _lost=~ok, _pre=ok & pre)


def _operating(decided: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """The flights at the tuned thresholds (threshold scale 1), and a note when the sweep has none."""
    if "threshold_scale" not in decided:
        return decided, ""
    s = decided["threshold_scale"].to_numpy(float)
    if np.any(np.isclose(s, 1.0)):
        return decided[np.isclose(s, 1.0)], ""
    first = float(np.min(s))
    return decided[np.isclose(s, first)], f" (no threshold scale 1 in the grid: scale {first:g} shown)"


def _far_texts(run: Any, name: str) -> tuple[str, str, str]:
    """Held-out FAR text, its verdict, and the sweep's fault-free FAR text for design ``name``."""
    held, verdicts = [], []
    for key, th in run.thresholds.items():
        if key.split("|")[0] != name:
            continue
        val = th.get("validation")
        if val:
            txt = f"{ci_text(val['far'], val['lo'], val['hi'])} ({val['false_alarms']}/{val['n']})"
            if txt not in held:  # variants tuned on one loop share their thresholds: listed once
                held.append(txt)
                verdicts.append(str(val.get("verdict", "")))
    free = run.metrics[
        (run.metrics["metric"] == "false_alarm_rate")
        & (run.metrics["fault_sensor"] < 0)
        & (run.metrics["design"] == name)
    ]
    if "threshold_scale" in free:
        free = free[np.isclose(free["threshold_scale"].to_numpy(float), 1.0)]
    free = free.drop_duplicates(subset=[c for c in ("persistence", "disturbance", "variant") if c in free])
    several = "variant" in free and free["variant"].nunique() > 1  # then every value says its variant
    sweep = [
        (f"{r.variant}: " if several else "") + f"{ci_text(r.value, r.lo, r.hi)} ({int(r.count)}/{int(r.n)})"
        for r in free.itertuples(index=False)
    ]
    return (
        ("; ".join(held) or "– (fixed thresholds)"),
        ("; ".join(v for v in verdicts if v) or "–"),
        ("; ".join(sweep) or "–"),
    )


def _mdf_cells(mdf: pd.DataFrame, name: str, sensors: Sequence[str]) -> dict[str, str]:
    if not len(mdf):
        return {}
    m = mdf[mdf["design"] == name]
    if "threshold_scale" in m:
        m = m[np.isclose(m["threshold_scale"].to_numpy(float), 1.0)]
    types = mdf["fault_type"].nunique() > 1
    signs = mdf["sign"].nunique() > 1
    several = "variant" in m and m["variant"].nunique() > 1
    out: dict[str, list[str]] = {}
    r: Any  # an MDF row: its fields are the table's columns (the stub types each as any scalar)
    for r in m.itertuples(index=False):
        s = target_name(int(r.fault_sensor), sensors)
        unit = magnitude_unit(s, r.fault_type)
        lab = "MDF " + " ".join(
            x
            for x in (r.fault_type if types else "", s, ("m<0" if r.sign < 0 else "m>0") if signs else "")
            if x
        )
        if r.status == "fitted":
            lo = "below grid" if r.mdf_lo == 0 else f"{r.mdf_lo:.3g}"
            hi = "beyond grid" if math.isinf(r.mdf_hi) else f"{r.mdf_hi:.3g}"
            txt = f"{r.mdf:.3g} {unit} [{lo}, {hi}]"
        elif r.status == "above grid":
            txt = f"> {r.max_magnitude:g} {unit}"
        elif r.status == "below grid":
            txt = f"≤ {r.min_magnitude:g} {unit}"
        elif r.status == "between grid points":
            txt = f"{r.mdf_lo:g}–{r.mdf_hi:g} {unit} (rates jump between these grid points)"
        else:
            txt = str(r.status)
        out.setdefault(lab, []).append((f"{r.variant}: " if several else "") + txt)
    return {k: "; ".join(v) for k, v in out.items()}


def _rate(k: int, n: int, level: float, method: str) -> tuple[float, float, float]:
    p, lo, hi = stats.proportion_interval(k, n, level, method)
    return float(p), float(lo), float(hi)


def _summary(
    run: Any, records: dict, f: pd.DataFrame, sensors: Sequence[str], mdf: pd.DataFrame
) -> pd.DataFrame:
    spec = run.spec
    rows = []
    for name, rec in records.items():
        d = run.designs.get(name)
        meta = getattr(d, "meta", None) or {}
        cfg = rec.get("config") or meta.get("config") or {}
        row: dict[str, Any] = {"design": name, "status": rec.get("status", "ok")}
        for lab, field in KEY_PARAMS:
            row[lab] = _fmt(cfg[field]) if field in cfg else "–"
        other = (
            {k: v for k, v in changed_fields(cfg).items() if k not in dict((b, a) for a, b in KEY_PARAMS)}
            if cfg
            else {}
        )
        row["other changes"] = ", ".join(f"{k} {_fmt(v)}" for k, v in other.items()) or "–"
        if d is None:
            rows.append(row | {"reason": rec.get("reason", "")})
            continue
        row["γ"] = float(meta.get("gamma", math.nan))
        row["γ_c"] = float(meta.get("gamma_c", math.nan))
        held, verdict, sweep = _far_texts(run, name)
        row |= {"held-out FAR": held, "verdict": verdict, "sweep fault-free FAR": sweep}
        g = f[f["design"] == name]
        n, ev = len(g), int(g["_eval"].sum())
        for lab, col, den in (("detected / evaluable", "_det", ev), ("correct / evaluable", "_correct", ev)):
            k = int(g[col].sum())
            p, lo, hi = _rate(k, den, spec.level, spec.method)
            row[lab] = f"{ci_text(p, lo, hi)} ({k}/{den})"
        k = int(g["_correct"].sum())
        row["score"], row["score_lo"], row["score_hi"] = _rate(k, n, spec.level, spec.method)
        row["correct / all faulty"] = f"{ci_text(row['score'], row['score_lo'], row['score_hi'])} ({k}/{n})"
        row["lost / pre-alarmed"] = f"{int(g['_lost'].sum())} / {int(g['_pre'].sum())}"
        row |= _mdf_cells(mdf, name, sensors)
        row["reason"] = ""
        rows.append(row)
    return pd.DataFrame(rows)


def _pairs(f: pd.DataFrame, a: str, b: str, keys: Sequence[str]) -> pd.DataFrame:
    """The faulty flights of designs a and b matched on their cell (every key but the design) and realization
    (``keys``: the cell columns the caller groups the pairs by)."""
    return pair_flights(f, "design", a, b, ["_det", "_correct", "_lost"])


def _holm(p: np.ndarray) -> np.ndarray:
    """Holm's step-down adjustment of a family of p-values (NaN kept)."""
    p = np.asarray(p, float)
    out = np.full_like(p, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok])]
    m, run_max = len(order), 0.0
    for i, j in enumerate(order):
        run_max = max(run_max, min(1.0, (m - i) * p[j]))
        out[j] = run_max
    return out


def _paired(
    f: pd.DataFrame,
    ref: str,
    names: Sequence[str],
    keys: Sequence[str],
    sensors: Sequence[str],
    level: float,
    seed: int,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    pooled, cells = [], []
    for b in names:
        m = _pairs(f, ref, b, keys)
        if m.empty:
            continue
        det, cor = (
            stats.mcnemar(m["_det_a"], m["_det_b"], _NO_EXACT_LIMIT),
            stats.mcnemar(m["_correct_a"], m["_correct_b"], _NO_EXACT_LIMIT),
        )
        dd = m["_correct_b"].to_numpy(float) - m["_correct_a"].to_numpy(float)
        est, lo, hi = (
            stats.bootstrap_ci(dd, "mean", level, 2000, seed) if dd.size > 1 else (dd.mean(), np.nan, np.nan)
        )
        pooled.append(
            {
                "design": b,
                "pairs": len(m),
                "ref correct": m["_correct_a"].mean(),
                "design correct": m["_correct_b"].mean(),
                "difference": est,
                "diff lo": lo,
                "diff hi": hi,
                "only ref": cor.b,
                "only design": cor.c,
                "McNemar p (isolation)": cor.pvalue,
                "ref detected": m["_det_a"].mean(),
                "design detected": m["_det_b"].mean(),
                "McNemar p (detection)": det.pvalue,
            }
        )
        rows = []
        for key, g in m.groupby(list(keys), dropna=False, sort=True):
            kd: dict[str, Any] = dict(zip(keys, key))  # the cell's keys, any column type
            cd = stats.mcnemar(g["_det_a"], g["_det_b"], _NO_EXACT_LIMIT)
            cc = stats.mcnemar(g["_correct_a"], g["_correct_b"], _NO_EXACT_LIMIT)
            rows.append(
                {
                    "design": b,
                    "fault": kd["fault_type"],
                    "sensor": target_name(int(kd["fault_sensor"]), sensors),
                    "magnitude": kd["magnitude"],
                    **{k: kd[k] for k in keys if k in _CONTEXT},
                    "pairs": len(g),
                    "det ref": g["_det_a"].mean(),
                    "det design": g["_det_b"].mean(),
                    "p det": cd.pvalue,
                    "correct ref": g["_correct_a"].mean(),
                    "correct design": g["_correct_b"].mean(),
                    "only ref": cc.b,
                    "only design": cc.c,
                    "p correct": cc.pvalue,
                }
            )
        t = pd.DataFrame(rows)
        t["Holm p correct"] = _holm(t["p correct"].to_numpy())
        cells.append(t)
    return pd.DataFrame(pooled), (pd.concat(cells, ignore_index=True) if cells else pd.DataFrame())


def _magnitude_tables(
    run: Any, names: Sequence[str], keys: Sequence[str], sensors: Sequence[str]
) -> list[str]:
    """Detection and correct-isolation rate (over evaluable flights) per cell, one column per design."""
    need = min_valid(run.spec)
    m = run.metrics[run.metrics["fault_sensor"] >= 0]
    if "threshold_scale" in m:
        m = m[np.isclose(m["threshold_scale"].to_numpy(float), 1.0)]
    L = []
    for metric, title in (
        ("detection_rate", "Detection rate"),
        ("correct_isolation_rate", "Correctly isolated"),
    ):
        mm = m[m["metric"] == metric]
        if mm.empty:
            continue
        rows = {}
        for r in mm.itertuples(index=False):
            k = tuple(getattr(r, c) for c in keys)
            s = target_name(int(r.fault_sensor), sensors)
            row = rows.setdefault(
                k,
                {
                    "fault": r.fault_type,
                    "sensor": s,
                    "m": f"{r.magnitude:g} {magnitude_unit(s, r.fault_type)}",
                    **{c: getattr(r, c) for c in keys if c in _CONTEXT},
                },
            )
            row[r.design] = ci_text(r.value, r.lo, r.hi) if r.n >= need else f"n/a ({int(r.n)} evaluable)"
        t = pd.DataFrame(
            [
                rows[k]
                for k in sorted(
                    rows,
                    key=lambda k: tuple(
                        str(x) if not isinstance(x, float) else f"{abs(x):012.6f}" for x in k
                    ),
                )
            ]
        )
        t = t[[c for c in t.columns if c not in names] + [n for n in names if n in t.columns]]
        L += [
            f"**{title}** over the evaluable flights (valid, not pre-alarmed; n/a: fewer than {need}), "
            f"{run.spec.level:.0%} {run.spec.method} intervals:\n",
            md_table(t) + "\n",
        ]
    return L


def design_section(
    run: Any, sensors: Sequence[str], mdf: pd.DataFrame
) -> tuple[list[str], dict[str, pd.DataFrame]]:
    """The report lines of the design comparison and its tables (``designs.csv``, ``design_pairs.csv``).

    Empty when the sweep has one design.  The first feasible design of the spec is the reference of the
    paired comparisons; the ranking is by the end-to-end correct-isolation rate over every faulty flight.
    """
    records = getattr(run, "design_records", None) or {n: {"name": n, "status": "ok"} for n in run.designs}
    if len(records) < 2:
        return [], {}
    spec = run.spec
    d, note = _operating(run.decided)
    f = _outcomes(d[d["fault_sensor"] >= 0])
    ctx = [c for c in _CONTEXT if c in f and f[c].astype(str).nunique() > 1]
    keys = ["fault_type", "fault_sensor", "magnitude"] + ctx
    summ = _summary(run, records, f, sensors, mdf)
    feasible = [n for n in records if n in run.designs]
    far = f"{100 * spec.far:g} %" if spec.threshold_file is None else "the given thresholds"
    L = [
        f"## Which design isolates best at {far}{' FAR' if spec.threshold_file is None else ''}\n",
        f"{len(records)} designs on the same flights (seed {spec.seed}: the same disturbances, faults and onsets for "
        "every design), each with its own thresholds"
        + (
            f" tuned to {far} false alarms per flight on the same "
            "fault-free tuning flights and checked on the same held-out "
            "flights"
            if spec.threshold_file is None
            else ""
        )
        + f"{note}. **Score**: correctly isolated faulty flights (primary rule `{spec.rules[0]}`) over *all* faulty "
        "flights of the design — a miss, a diverged (lost) or a pre-alarmed flight counts against it — with its "
        f"{spec.level:.0%} {spec.method} interval. Detected / correct over evaluable flights exclude lost and "
        "pre-alarmed ones, as the rest of the report does.\n",
    ]
    ok = summ[summ["status"] == "ok"].sort_values("score", ascending=False, kind="stable")
    pooled, cells = (
        _paired(f, feasible[0], feasible[1:], keys, sensors, spec.level, spec.seed)
        if len(feasible) > 1
        else (pd.DataFrame(), pd.DataFrame())
    )
    if len(ok):
        L.append(_verdict(ok, f, keys, spec) + "\n")
    ranked = pd.concat([ok, summ[summ["status"] != "ok"]])
    params = (
        ["design"]
        + [lab for lab, _ in KEY_PARAMS]
        + ["other changes"]
        + [c for c in ("γ", "γ_c") if c in summ]
    )
    results = [
        c for c in ranked.columns if c not in params + ["status", "score", "score_lo", "score_hi", "reason"]
    ]
    L += [
        "Parameters (the spec's order; γ: observer H∞ bound, γ_c: controller):\n",
        md_table(summ[params].astype(object).fillna("–"), floatfmt=".4g") + "\n",
        "Results, best first (held-out FAR: the tuning's validation flights; lost: diverged or non-finite "
        "flights of all faulty ones; MDF: minimum detectable bias, P(detect) ≥ "
        f"{spec.detection_target:g}, with its bootstrap interval):\n",
        md_table(ok[["design"] + results].astype(object).fillna("–"), floatfmt=".4g") + "\n",
    ]
    bad = summ[summ["status"] != "ok"]
    if len(bad):
        L.append(
            "Infeasible designs (left out of the sweep; their failure is cached, delete the cache entry to "
            "try again):\n"
        )
        for r in bad.itertuples(index=False):
            rec = records[r.design]
            L.append(
                f"- **{r.design}** (key `{rec.get('key')}`): {rec.get('error', '')}: {rec.get('reason', '')}"
            )
        L.append("")
    L += _magnitude_tables(run, feasible, keys, sensors)
    if len(pooled):
        L += [
            f"**Paired against the reference `{feasible[0]}`** (the same flights, end-to-end outcomes; exact "
            "McNemar on the flights only one of the two got right; difference = design − reference in correctly "
            f"isolated share, {spec.level:.0%} paired bootstrap):\n",
            md_table(pooled, floatfmt=".3g") + "\n",
            "Per cell (p-values unadjusted; `Holm p correct`: Holm's adjustment over the cells of each design):\n",
            md_table(cells, floatfmt=".3g") + "\n",
        ]
    out = summ.copy()
    for c in ("key", "design_hash", "path", "synthesized"):
        out[c] = [records[n].get(c) for n in out["design"]]
    return L, {"designs.csv": out, "design_pairs.csv": cells}


def _verdict(ok: pd.DataFrame, f: pd.DataFrame, keys: Sequence[str], spec: Any) -> str:
    """The headline: the best design, and whether the runner-up is told apart on these flights."""
    best = ok.iloc[0]
    txt = (
        f"**Best: `{best['design']}`**, {100 * best['score']:.1f} % [{100 * best['score_lo']:.1f}, "
        f"{100 * best['score_hi']:.1f}] of the faulty flights correctly isolated"
    )
    if "fail" in str(best.get("verdict", "")):
        txt += " — caution: its held-out false-alarm rate fails the target"
    if len(ok) < 2:
        return txt + "."
    second = ok.iloc[1]
    m = _pairs(f, best["design"], second["design"], keys)
    mc = stats.mcnemar(m["_correct_a"], m["_correct_b"], _NO_EXACT_LIMIT)
    txt += (
        f"; runner-up `{second['design']}` {100 * second['score']:.1f} %: on the same {len(m)} flights "
        f"{mc.b} were correct only with `{best['design']}` and {mc.c} only with `{second['design']}`, exact "
        f"McNemar p = {mc.pvalue:.3g}"
    )
    lost_b, lost_s = int(m["_lost_a"].sum()), int(m["_lost_b"].sum())
    if lost_b > lost_s:
        txt += (
            f"; note that `{best['design']}` loses more flights ({lost_b} diverged or non-finite vs {lost_s}): "
            "see the cells where it has no rate"
        )
    if mc.pvalue >= 1 - spec.level:
        txt += (
            f" — not told apart at the {1 - spec.level:.0%} level on these flights (more flights per point, "
            "or magnitudes where the designs differ, would settle it)"
        )
    return txt + "."
