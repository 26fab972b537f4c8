"""Assembling a run's result: the per-realization table and named arrays from the chunk outputs.

One row per realization: the primary fault's parameters (and every slot's when there are several), the
split, the status, the largest tilt before and after the split, the realization's plant
(:mod:`lpvjax.sim.uncertainty`), the per-flight pre-window moments that calibrate the baseline detectors
(:mod:`lpvjax.sim.blocks.detector`) and, with the on-line supervisor, its decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .blocks.detector import MOMENT_COLUMNS
from .blocks.evaluation import Alarms, Peaks
from .faults import FAULT_TYPES, NONE
from .plan import Plan
from .results import SimResult, TrackingErrors
from .step import STATUS
from .uncertainty import PLANT_FIELDS

__all__ = ["assemble"]


def assemble(plan: Plan, parts: Sequence[dict[str, np.ndarray]], start: int = 0) -> SimResult:
    """Build the result (table and named arrays) from chunk outputs (in order); ``meta`` is left empty."""
    cat = {k: np.concatenate([p_[k] for p_ in parts], axis=0) for k in parts[0] if k != "compile_s"}
    cfg = plan.cfg
    N = cat["status"].shape[0]
    K = cfg.n_steps
    tab: dict[str, Any] = {"realization": np.arange(start, start + N)}
    F = cfg.n_faults
    typ = cat["fault_type"].reshape(N, F)
    if F:
        act = typ != NONE
        on = np.where(act, cat["fault_onset"].reshape(N, F), np.inf)
        prim = np.argmin(on, axis=1)
        rows = np.arange(N)
        has = act[rows, prim]
        g = lambda key: cat[key].reshape(N, F)[rows, prim]  # noqa: E731
        tab["fault_sensor"] = np.where(has, g("fault_sensor"), -1).astype(int)
        tab["fault_type"] = np.where(has, np.array(FAULT_TYPES, dtype=object)[g("fault_type")], "none")
        tab["magnitude"] = np.where(has, g("fault_magnitude"), 0.0)
        tab["onset"] = np.where(has, g("fault_onset"), np.inf)
        tab["end"] = np.where(has, g("fault_end"), np.inf)
        tab["frequency"] = np.where(has, g("fault_frequency"), 0.0)
        tab["n_faults"] = act.sum(axis=1)
    else:
        tab.update(
            {
                "fault_sensor": np.full(N, -1),
                "fault_type": np.full(N, "none", dtype=object),
                "magnitude": np.zeros(N),
                "onset": np.full(N, np.inf),
                "end": np.full(N, np.inf),
                "frequency": np.zeros(N),
                "n_faults": np.zeros(N, int),
            }
        )
    k_split = np.minimum(cat["k_split"].astype(np.int64), K)
    tab["split"] = np.where(k_split < K, k_split * cfg.dt, np.inf)
    tab["status"] = np.array(STATUS, dtype=object)[cat["status"]]
    if F > 1:
        for i in range(F):
            tab[f"slot{i}_type"] = np.array(FAULT_TYPES, dtype=object)[typ[:, i]]
            for fld in ("sensor", "magnitude", "onset", "end", "frequency"):
                tab[f"slot{i}_{fld}"] = cat[f"fault_{fld}"].reshape(N, F)[:, i]
    nan_if_empty = lambda v: np.where(np.isneginf(v), np.nan, np.asarray(v, float))  # noqa: E731
    peaks = Peaks(*(nan_if_empty(cat[f"peaks_{k}"]) for k in Peaks._fields))
    n_pre = np.clip(k_split - plan.k_start, 0, None)[:, None]
    n_post = (K - np.maximum(k_split, plan.k_start))[:, None]
    sse_pre, sse_post = (np.asarray(cat[f"tracking_{k}"], float) for k in ("sse_pre", "sse_post"))
    with np.errstate(invalid="ignore", divide="ignore"):
        tracking = TrackingErrors(
            rmse_pre=np.where(n_pre > 0, np.sqrt(sse_pre / np.maximum(n_pre, 1)), np.nan),
            rmse_post=np.where(n_post > 0, np.sqrt(sse_post / np.maximum(n_post, 1)), np.nan),
            peak_pre=nan_if_empty(cat["tracking_peak_pre"]),
            peak_post=nan_if_empty(cat["tracking_peak_post"]),
        )
    alarms = Alarms(*(np.asarray(cat[f"alarms_{k}"], float) for k in Alarms._fields))
    if "tilt" in cat:  # largest tilt (rad) before and after the split
        tilt = nan_if_empty(cat["tilt"])
        tab["tilt_peak_pre"], tab["tilt_peak_post"] = tilt[:, 0], tilt[:, 1]
    if "plant" in cat:  # the realization's plant (scenario [plant])
        for j, name in enumerate(PLANT_FIELDS):
            tab[f"plant_{name}"] = np.asarray(cat["plant"], float)[:, j]
    if "mom" in cat:  # pre-window moments of the residual norms and innovations (detector calibration)
        mom = np.asarray(cat["mom"], float)
        with np.errstate(invalid="ignore", divide="ignore"):
            per = mom / np.where(n_pre > 0, n_pre, np.nan)[:, :, None]
        for i, c in enumerate(MOMENT_COLUMNS):
            for j, name in enumerate(list(plan.info.sensors)):
                tab[f"{c}_{name}"] = per[:, i, j]
    if "sup_iso" in cat:  # the on-line supervisor's decision (reconfigure on)
        tab["online_alarm"] = np.asarray(cat["sup_t_alarm"], float)
        tab["online_isolated"] = np.asarray(cat["sup_iso"]).astype(int)
        tab["online_decided"] = np.asarray(cat["sup_t_decide"], float)
        tab["online_decisions"] = np.asarray(cat["sup_n_dec"]).astype(int)
        corr = np.asarray(cat["sup_corr"], float)
        for j, name in enumerate(list(plan.info.sensors)):  # accommodation: total correction per sensor
            tab[f"online_correction_{name}"] = corr[:, j]
    return SimResult(
        table=pd.DataFrame(tab),
        peaks=peaks,
        alarms=alarms,
        thresholds=plan.thresholds.copy(),
        tracking=tracking,
        meta={},
    )
