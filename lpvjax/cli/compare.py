"""``lpvjax compare A B``: paired comparison of two runs on the same seeds.

A and B are sweep folders (``points/``) or simulate folders
(``realizations.parquet`` + ``alarms.npz``).  Cells are matched on fault
type, sensor, magnitude and onset; realizations on their index (the same
seeds).  Detections: McNemar; delays: Mann–Whitney U and a paired bootstrap
of the median difference.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..io import atomic_write_table

KEYS = ["fault_type", "fault_sensor", "magnitude", "onset"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", help="first run (sweep or simulate output folder)")
    p.add_argument("b", help="second run")
    p.add_argument("--window", type=float, default=2.0, help="isolation window for simulate folders (s)")
    p.add_argument("--level", type=float, default=0.95)
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.add_argument("--csv", default=None, help="also write the table as CSV")


def _load(path: str, window: float) -> pd.DataFrame:

    p = Path(path)
    if (p / "points").is_dir():
        files = sorted((p / "points").glob("*.parquet"))
        if not files:
            raise ConfigError(f"{p}/points holds no finished points")
        return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    if (p / "realizations.parquet").exists():
        from ..evaluate.isolation import decide
        from ..sim import load_result

        res = load_result(p)
        return decide(res, 0, incidence=np.asarray(res.meta["incidence"]), window=window)
    raise ConfigError(f"{p}: neither a sweep folder (points/) nor a simulate folder (realizations.parquet)")


def compare_tables(a: pd.DataFrame, b: pd.DataFrame, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per matched cell: detection rates, McNemar p, delay medians, Mann–Whitney and paired-bootstrap p."""
    from ..evaluate import stats

    rows = []
    fa, fb = a[a["fault_sensor"] >= 0], b[b["fault_sensor"] >= 0]
    for key, ga in fa.groupby(KEYS, sort=True):
        sel = np.ones(len(fb), bool)
        for k, v in zip(KEYS, key):
            sel &= (fb[k] == v).to_numpy()
        gb = fb.loc[sel]
        if gb.empty:
            continue
        m = ga.merge(gb, on="realization", suffixes=("_a", "_b"))
        m = m[(m["status_a"] == "ok") & (m["status_b"] == "ok")]
        if m.empty:
            continue
        mc = stats.mcnemar(m["detected_a"], m["detected_b"])
        u, pu = stats.mann_whitney(m["detection_delay_a"], m["detection_delay_b"])
        pb = stats.paired_bootstrap(m["detection_delay_a"], m["detection_delay_b"], "median", level, seed=seed)
        rows.append(dict(zip(KEYS, key)) | {
            "n_pairs": len(m), "det_a": m["detected_a"].mean(), "det_b": m["detected_b"].mean(),
            "a_only": mc.b, "b_only": mc.c, "mcnemar_p": mc.pvalue, "mcnemar": mc.method,
            "delay_med_a": np.nanmedian(m["detection_delay_a"]) if m["detected_a"].any() else np.nan,
            "delay_med_b": np.nanmedian(m["detection_delay_b"]) if m["detected_b"].any() else np.nan,
            "mw_p": pu, "delay_diff_med": pb["estimate"], "diff_lo": pb["lo"], "diff_hi": pb["hi"],
            "boot_p": pb["pvalue"]})
    return pd.DataFrame(rows)


def run(args: argparse.Namespace) -> int:

    t = compare_tables(_load(args.a, args.window), _load(args.b, args.window), args.level, args.seed)
    if t.empty:
        raise ConfigError("compare: no matching faulty cells (same fault type, sensor, magnitude, onset) in A and B")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(t.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if args.csv:
        atomic_write_table(args.csv, t, "csv")
    return 0
