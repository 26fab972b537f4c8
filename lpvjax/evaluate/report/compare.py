"""Paired comparison of two runs on the same seeds (``lpvjax compare``).

A and B are sweep folders (``points/``) or simulate folders
(``realizations.parquet`` + ``alarms.npz``).  Cells are matched on fault
type, sensor, magnitude and onset; realizations on their index (the same
seeds).  Detections: McNemar.  Delays: paired, with misses *censored*: a missed
flight's delay is set past the end of its detection interval (``+inf``: slower
than any detection), and the censored delays are compared by a Wilcoxon
signed-rank test (exact or Monte Carlo sign flips of the signed ranks,
:func:`lpvjax.evaluate.stats.sign_flip_test`), so a design that misses more
cannot look faster.  Paired delays closer than :data:`DELAY_RESOLUTION` (relative to the alarm time) are the
same delay: a float32 run against a float64 one differs by the rounding of its times, not by a sample.  Pairs
where either flight diverged or was pre-alarmed (a false alarm before onset) are left out and counted.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from ...choices import Detector
from ...errors import ConfigError
from ...io import MANIFEST, NO_RECORD, read_checked_table
from ...sim import load_result
from .. import stats
from ..decisions.isolation import decide

__all__ = [
    "KEYS",
    "load_run",
    "run_seed",
    "check_pair",
    "censored_delays",
    "signed_rank_test",
    "compare_tables",
    "same_delays",
    "DELAY_RESOLUTION",
]

KEYS = ["fault_type", "fault_sensor", "magnitude", "onset"]
#: Two paired delays are the same delay when they differ by less than this fraction of the alarm time (onset +
#: delay) plus a microsecond: about 8 float32 roundings of a time, far below any sample step (alarms fall on
#: samples, so two runs of one flight differ by whole steps or by rounding).
DELAY_RESOLUTION = 1e-6
#: The attribute :func:`load_run` sets on the table of a simulate folder flown without thresholds.
NO_THRESHOLDS = "lpvjax_decided_without_thresholds"
#: Further cell columns matched when both runs have them (a sweep's detectors, loop variants, ...): flights are
#: paired only within the same cell, never across detectors or variants.
MATCH_KEYS = ["detector", "variant", "persistence", "threshold_scale", "disturbance"]


def load_run(path: str | Path, window: float = 2.0) -> pd.DataFrame:
    """The decided table of a run: a sweep folder (its points) or a simulate folder (its own decisions when
    ``lpvjax simulate --thresholds`` made them, else decided at column 0 with the peak signature, ``window`` s).

    Raises
    ------
    ConfigError
        Neither kind of folder, or a sweep with no finished point.
    """
    p = Path(path)
    if (p / "points").is_dir():
        named = sweep_points(p)
        if named is not None:  # a finished sweep: the points of its report, checked
            if not named:
                raise ConfigError(f"{p}/{MANIFEST} names no points: its report is of no finished point")
            return pd.concat([_read_named(p, h) for h in named], ignore_index=True)
        files = sorted((p / "points").glob("*.parquet"))  # a sweep without its report yet: what it holds
        if not files:
            raise ConfigError(f"{p}/points holds no finished points")
        return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    if (p / "realizations.parquet").exists() or (
        p / "realizations.csv"
    ).exists():  # simulate --format csv too
        res = load_result(p)
        if "isolated" in res.table.columns and res.meta.get("decision_rule"):
            return res.table  # decided by `lpvjax simulate --thresholds` (its rule and window, in run.json)
        t = decide(res, 0, incidence=np.asarray(res.meta["incidence"]), window=window)
        t.attrs[NO_THRESHOLDS] = True  # decided at the first threshold column: said when nothing pairs
        return t
    raise ConfigError(
        f"{p}: neither a sweep folder (points/) nor a simulate folder (realizations.parquet or .csv)"
    )


def sweep_manifest(path: str | Path) -> dict | None:
    """A sweep folder's ``manifest.json`` (``None``: none, or not a readable object)."""
    try:
        man = json.loads((Path(path) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    return man if isinstance(man, dict) else None


def sweep_points(path: str | Path) -> list[str] | None:
    """The point hashes of a finished sweep's report: its manifest's ``points`` (or, where the manifest does not
    list them, the ``point_hash`` column of the ``results.parquet`` it names); ``None`` without a manifest."""
    man = sweep_manifest(path)
    if man is None:
        return None
    if isinstance(man.get("points"), list):
        return [str(h) for h in man["points"]]
    if "results.parquet" in (man.get("files") or {}):
        try:
            return sorted(
                set(pd.read_parquet(Path(path) / "results.parquet")["point_hash"].dropna().astype(str))
            )
        except Exception:  # noqa: BLE001 -- unreadable: said as such below
            pass
    raise ConfigError(f"compare: {path}/{MANIFEST} names no points; re-run the sweep in {path} to finish it")


def _read_named(p: Path, h: str) -> pd.DataFrame:
    """The point file ``h`` of the sweep in ``p``, checked against its key and checksum (one-line ConfigError)."""
    f = p / "points" / f"{h}.parquet"
    if not f.exists():
        raise ConfigError(f"compare: {f}, a point of {p}'s report, is missing; re-run the sweep in {p}")
    tab, problem = read_checked_table(f, {"key": h})
    if tab is None and problem == NO_RECORD:  # written before points carried their record: its hash column
        t = pd.read_parquet(f)
        tab, problem = (
            (t, None)
            if set(t.get("point_hash", pd.Series(dtype=str)).astype(str)) == {h}
            else (None, problem)
        )
    if tab is None:
        raise ConfigError(f"compare: {f} is {problem}; re-run the sweep in {p} to recompute it")
    return tab


def run_seed(path: str | Path) -> int | None:
    """The seed of a run's flights: a simulate folder's ``run.json``, a sweep's ``manifest.json`` (recorded
    there); ``None`` when the folder does not say."""
    p = Path(path)
    for name in ("run.json", "manifest.json"):
        try:
            seed = json.loads((p / name).read_text()).get("seed")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(seed, int):
            return seed
    return None


def check_pair(a: str | Path, b: str | Path) -> None:
    """Two different runs on the same seeds (one-line ConfigError otherwise): a paired comparison pairs flight
    r of A with flight r of B, which are the same realization only with the same seed."""
    if Path(a).resolve() == Path(b).resolve():
        raise ConfigError(f"compare: A and B are the same folder ({a}): give two runs")
    sa, sb = run_seed(a), run_seed(b)
    if sa is not None and sb is not None and sa != sb:
        raise ConfigError(
            f"compare: A has seed {sa} but B seed {sb}: the paired tests need the same flights; "
            "re-run one of them with the other's seed"
        )


def censored_delays(t: pd.DataFrame) -> np.ndarray:
    """Detection delays with misses censored at ``+inf`` (slower than any detection)."""
    d = t["detection_delay"].to_numpy(float)
    return np.where(t["detected"].to_numpy(bool), d, np.inf)


def signed_rank_test(x, y, n_perm: int = 4000, seed: int = 0) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired ``x − y`` (``inf`` allowed: censored values).

    Pairs equal on both sides (both censored, or the same delay) carry no sign and are dropped; the
    ranks of ``|x − y|`` (an infinite difference ranks above every finite one) get the differences'
    signs, and their mean is tested against 0 by sign flips (exact up to 16 pairs).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    both_inf = np.isinf(x) & np.isinf(y) & (np.sign(x) == np.sign(y))
    with np.errstate(invalid="ignore"):
        d = np.where(both_inf, 0.0, x - y)
    d = d[d != 0]
    if d.size < 2:
        return float("nan")
    r = rankdata(np.abs(d)) * np.sign(d)
    return stats.sign_flip_test(r, "mean", n_perm=n_perm, seed=seed)


def _median(v: np.ndarray) -> float:
    return float(np.median(v)) if v.size else float("nan")


def compare_tables(a: pd.DataFrame, b: pd.DataFrame, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per matched cell: detection rates (McNemar) and censored paired delays (Wilcoxon signed rank).

    Columns: ``n_pairs`` (both flights valid and not pre-alarmed), ``n_excluded`` (pairs left out),
    ``det_a``, ``det_b``, ``det_diff`` (A − B) with its paired-bootstrap interval ``det_diff_lo`` /
    ``det_diff_hi`` at ``level``, ``a_only``, ``b_only``, ``mcnemar_p``, ``mcnemar``; ``delay_med_a`` /
    ``delay_med_b`` (median of the censored delays, s: ``inf`` when half or more were missed),
    ``delay_diff_med`` (median of the paired differences A − B of the censored delays; negative: A
    faster), ``delay_p`` (signed-rank p-value) and ``delay_test``; where both tables have ``isolated``,
    ``iso_a`` / ``iso_b`` (share of the pairs detected and isolated to the faulty sensor) and ``iso_mcnemar_p``.
    """
    rows = []
    # a table without the pre-alarmed column sets no flight apart; one without a detector column is the GOS's
    a, b = (t if "pre_alarmed" in t else t.assign(pre_alarmed=False) for t in (a, b))
    a, b = (t if "detector" in t else t.assign(detector=Detector.GOS.value) for t in (a, b))
    a, b = (t.assign(disturbance=t["disturbance"].fillna(-1.0)) if "disturbance" in t else t for t in (a, b))
    keys = KEYS + [k for k in MATCH_KEYS if k in a and k in b]
    for name, t in (("A", a), ("B", b)):
        if "design" in t and t["design"].nunique() > 1:
            raise ConfigError(
                f"compare: run {name} holds several designs ({', '.join(map(str, pd.unique(t['design'])))}): "
                "compare two runs of one design each (a sweep's own report compares its designs)"
            )
    fa, fb = a[a["fault_sensor"] >= 0], b[b["fault_sensor"] >= 0]
    matched = {"cells": 0, "pairs": 0, "lost_a": 0, "lost_b": 0, "pre_a": 0, "pre_b": 0}
    for key, ga in fa.groupby(keys, sort=True):
        sel = np.ones(len(fb), bool)
        for k, v in zip(keys, key):
            sel &= (fb[k] == v).to_numpy()
        gb = fb.loc[sel]
        if gb.empty:
            continue
        if ga["realization"].duplicated().any() or gb["realization"].duplicated().any():
            raise ConfigError(
                f"compare: a cell ({', '.join(f'{k}={v}' for k, v in zip(keys, key))}) holds a "
                "realization twice: the runs differ in a cell column compare does not match on"
            )
        m = ga.merge(gb, on="realization", suffixes=("_a", "_b"))
        keep = (m["status_a"] == "ok") & (m["status_b"] == "ok")
        keep &= ~(m["pre_alarmed_a"].astype(bool) | m["pre_alarmed_b"].astype(bool))
        excluded = int((~keep).sum())
        _count_pairs(matched, m)
        m = m[keep]
        if m.empty:
            continue
        mc = stats.mcnemar(m["detected_a"], m["detected_b"])
        dd = m["detected_a"].to_numpy(float) - m["detected_b"].to_numpy(float)
        est, lo, hi = (
            stats.bootstrap_ci(dd, "mean", level, 2000, seed) if dd.size > 1 else (dd.mean(), np.nan, np.nan)
        )
        ca = censored_delays(
            m.rename(columns={"detection_delay_a": "detection_delay", "detected_a": "detected"})
        )
        cb = censored_delays(
            m.rename(columns={"detection_delay_b": "detection_delay", "detected_b": "detected"})
        )
        cell: dict[str, Any] = dict(zip(keys, key))
        cb = same_delays(ca, cb, np.full(len(m), float(cell["onset"])))
        with np.errstate(invalid="ignore"):
            diff = np.where(np.isinf(ca) & np.isinf(cb), 0.0, ca - cb)
        rows.append(
            dict(zip(keys, key))
            | {
                "n_pairs": len(m),
                "n_excluded": excluded,
                "det_a": m["detected_a"].mean(),
                "det_b": m["detected_b"].mean(),
                "det_diff": est,
                "det_diff_lo": lo,
                "det_diff_hi": hi,
                "a_only": mc.b,
                "b_only": mc.c,
                "mcnemar_p": mc.pvalue,
                "mcnemar": mc.method,
                "delay_med_a": _median(ca),
                "delay_med_b": _median(cb),
                "delay_diff_med": _median(diff),
                "delay_p": signed_rank_test(ca, cb, seed=seed),
                "delay_test": "Wilcoxon signed rank, misses censored at +inf",
            }
            | _isolation_pair(m, int(cell["fault_sensor"]))
        )
    if not rows and matched["cells"]:
        raise ConfigError(
            _no_pairs_message(matched, [n for n, t in (("A", a), ("B", b)) if t.attrs.get(NO_THRESHOLDS)])
        )
    out = pd.DataFrame(rows)
    if "disturbance" in out:
        out["disturbance"] = out["disturbance"].where(
            out["disturbance"] != -1.0
        )  # the scenario's own amplitude
    # the matched cell columns that are the same in every row say nothing: left out
    return out.drop(columns=[k for k in MATCH_KEYS if k in out and out[k].nunique(dropna=False) <= 1])


def _isolation_pair(m: pd.DataFrame, sensor: int) -> dict:
    """Correct isolation (detected and isolated to the faulty sensor) of the pairs in A and in B, McNemar on the
    pairs where they differ: ``iso_a``, ``iso_b`` (over the pairs), ``iso_mcnemar_p`` (empty without the
    ``isolated`` column)."""
    if "isolated_a" not in m or "isolated_b" not in m:
        return {}
    ia = m["detected_a"].to_numpy(bool) & (m["isolated_a"].to_numpy() == sensor)
    ib = m["detected_b"].to_numpy(bool) & (m["isolated_b"].to_numpy() == sensor)
    mc = stats.mcnemar(ia, ib)
    return {"iso_a": ia.mean(), "iso_b": ib.mean(), "iso_mcnemar_p": mc.pvalue}


def same_delays(a: np.ndarray, b: np.ndarray, onset: np.ndarray) -> np.ndarray:
    """``b`` with each finite delay within :data:`DELAY_RESOLUTION` of ``a``'s set to ``a``'s (a tie)."""
    with np.errstate(invalid="ignore"):
        tol = DELAY_RESOLUTION * (1.0 + np.abs(onset) + np.abs(a))
        close = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= tol)
    return np.where(close, a, b)


def _count_pairs(matched: dict, m: pd.DataFrame) -> None:
    """Add one matched cell's flight pairs to ``matched``: how many, lost (not ok) and pre-alarmed per run."""
    matched["cells"] += 1
    matched["pairs"] += len(m)
    for r in ("a", "b"):
        matched[f"lost_{r}"] += int((m[f"status_{r}"] != "ok").sum())
        matched[f"pre_{r}"] += int(m[f"pre_alarmed_{r}"].astype(bool).sum())


def _no_pairs_message(matched: dict, unthresholded: list[str]) -> str:
    """Why cells match but no pair of flights can be compared (all pre-alarmed or lost), in one line."""
    n = matched["pairs"]
    if unthresholded:
        return (
            f"compare: {matched['cells']} faulty cells match, but none of their {n} flight pairs is evaluable in "
            f"both runs: {' and '.join(unthresholded)} flew without thresholds (its table is decided at its first "
            f"threshold column, not at tuned thresholds): pre-alarmed A {matched['pre_a']}/{n}, B {matched['pre_b']}/{n}, "
            f"diverged or non-finite A {matched['lost_a']}/{n}, B {matched['lost_b']}/{n}; compare runs flown with "
            "--thresholds (lpvjax simulate --thresholds THR.json)"
        )
    return (
        f"compare: {matched['cells']} faulty cells match, but none of their {n} flight pairs is evaluable in "
        f"both runs: pre-alarmed (a false alarm before onset) A {matched['pre_a']}/{n}, B {matched['pre_b']}/{n}; "
        f"diverged or non-finite A {matched['lost_a']}/{n}, B {matched['lost_b']}/{n} (thresholds too low for "
        "the scenario flown? tune them on it: lpvjax tune --scenario)"
    )
