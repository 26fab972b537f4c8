"""Minimum detectable fault: the smallest fault magnitude whose detection rate reaches a target."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..errors import ConfigError
from . import stats

__all__ = ["minimum_detectable"]


def minimum_detectable(
    cells: pd.DataFrame,
    target: float = 0.95,
    by: Sequence[str] = ("fault_sensor", "fault_type"),
    level: float = 0.95,
    method: str = "wilson",
) -> pd.DataFrame:
    """Minimum detectable fault per group from detection counts per magnitude.

    Parameters
    ----------
    cells : DataFrame
        One row per magnitude: the ``by`` columns, ``magnitude``,
        ``detected`` (count) and ``n`` (valid faulty realizations).
    target : float
        Required detection rate.
    by : sequence of str
        Grouping columns.

    Returns
    -------
    DataFrame
        Per group: ``mdf`` — the smallest |magnitude| from which the
        observed detection rate stays ≥ target at every larger magnitude of
        the grid (robust to one noisy cell); ``mdf_lo`` — the same with the
        interval's upper bound (the smallest magnitude that might reach the
        target); ``mdf_hi`` — with the lower bound (from here on the target
        is reached with confidence).  NaN where never reached on the grid.
        A magnitude with ``n == 0`` (no valid realization) never counts as
        reaching the target.
    """
    if not 0.0 < target < 1.0:
        raise ConfigError(f"target: detection-rate target must be in (0, 1), got {target}")
    rows = []
    by = list(by)
    for key, g in cells.groupby(by, sort=True, dropna=False):
        g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
        rate, lo, hi = stats.proportion_interval(g["detected"].to_numpy(float), g["n"].to_numpy(float),
                                                 level, method)
        mags = g["_m"].to_numpy(float)

        def first_from(ok: np.ndarray) -> float:
            # smallest magnitude from which ok holds at every larger grid point
            tail = np.flip(np.cumprod(np.flip(ok.astype(int)))).astype(bool)
            return float(mags[np.argmax(tail)]) if tail.any() else math.nan

        # a magnitude with no valid realization (all diverged/non-finite) supports nothing, not even
        # through its vacuous [0, 1] interval
        has = g["n"].to_numpy(float) > 0
        key = key if isinstance(key, tuple) else (key,)
        rows.append(dict(zip(by, key)) | {
            "target": target, "mdf": first_from(has & (np.nan_to_num(rate) >= target)),
            "mdf_lo": first_from(has & (hi >= target)), "mdf_hi": first_from(has & (lo >= target)),
            "max_magnitude": float(mags.max()) if mags.size else math.nan})
    return pd.DataFrame(rows)
