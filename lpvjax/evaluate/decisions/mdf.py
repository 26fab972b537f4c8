"""Minimum detectable fault: the fault magnitude whose detection probability reaches a target.

Per group (sensor, fault type, variant and the *sign* of the magnitude -- a fault of −0.5 m is not one of
+0.5 m) the detection probability is modelled as a logistic curve in log-magnitude,
``P(detect | m) = 1 / (1 + exp(−(a + b (log|m| − c))))`` with ``b ≥ 0``, fitted by maximum likelihood to
the detection counts of every magnitude of the grid at once (damped Newton, vectorized over bootstrap replicates), so one noisy cell cannot
void the estimate.  The MDF is the magnitude where the curve crosses the target; its interval is a
parametric bootstrap (every cell's count redrawn from the fitted curve with the cell's own number of
flights, the curve refitted, the crossing recomputed) -- one joint statement over the grid, unlike
per-magnitude interval bounds; the deviance goodness-of-fit p-value says when the curve does not describe
the cells.  Cells with fewer
evaluable flights than ``min_n`` (diverged, non-finite, pre-alarmed) are left out of the fit and listed.

When the cells are separated — no detection below some magnitude, every flight detected above it, at most one
mixed cell between (complete or quasi-complete separation: the likelihood grows without bound with the slope) —
the curve's crossing is not identified by the data beyond two neighbouring magnitudes: the bounded fit would pin
it next to the mixed cell with a spuriously tight interval.  The status is then ``"between grid points"``:
``mdf`` is NaN and ``mdf_lo`` / ``mdf_hi`` are the two magnitudes that bracket the crossing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as _st
from scipy.special import expit, logit

from ...errors import ConfigError

__all__ = ["minimum_detectable", "fit_logistic", "SLOPE_MAX"]

#: Upper bound of the slope ``b`` (per unit of log-magnitude): a grid whose rates jump from 0 to 1
#: between two magnitudes (complete separation) has no finite maximum-likelihood slope; the bound keeps
#: the curve steep but finite, and the MDF then lies between the two magnitudes.
SLOPE_MAX = 60.0


def _separated(m, k, n, target) -> tuple[float, float] | None:
    """The two magnitudes bracketing the target crossing when the cells are (quasi-)separated, else ``None``."""
    order = np.argsort(m)
    m, k, n = m[order], k[order], n[order]
    full, none = k >= n, k <= 0
    notfull = np.flatnonzero(~full)
    if notfull.size == 0:
        return None
    j = int(notfull[-1])  # every cell above j is fully detected
    if not np.all(none[:j]):  # a second mixed (or detected) cell below j: not separated
        return None
    if k[j] / n[j] < target:
        return (float(m[j]), float(m[j + 1])) if j + 1 < m.size else None
    return (float(m[j - 1]), float(m[j])) if j >= 1 else None


def _nll(a, b, x, k, n):
    eta = a[..., None] + b[..., None] * x
    return np.sum(n * np.logaddexp(0.0, eta) - k * eta, axis=-1)


def fit_logistic(x, k, n, start=None, iters: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Maximum-likelihood ``(a, b)`` of ``logit P = a + b x`` with ``0 <= b <= SLOPE_MAX``.

    ``k`` may hold many count vectors (shape ``(R, C)``, e.g. bootstrap replicates), fitted at once by a
    damped, projected Newton iteration (the negative log-likelihood is convex); returns arrays of shape
    ``(R,)`` (scalars' arrays for one vector).
    """
    x = np.asarray(x, float)
    k = np.atleast_2d(np.asarray(k, float))
    n = np.broadcast_to(np.asarray(n, float), k.shape)
    R = k.shape[0]
    if start is None:
        rate = np.clip(k.sum(1) / n.sum(1), 1e-3, 1 - 1e-3)
        a, b = logit(rate), np.ones(R)
    else:
        a, b = (np.broadcast_to(np.asarray(v, float), (R,)).copy() for v in start)
    f = _nll(a, b, x, k, n)
    for _ in range(iters):
        p = expit(a[:, None] + b[:, None] * x)
        r = n * p - k
        w = n * p * (1 - p) + 1e-12
        ga, gb = r.sum(1), (r * x).sum(1)
        haa, hab, hbb = w.sum(1), (w * x).sum(1), (w * x * x).sum(1)
        det = haa * hbb - hab * hab
        da = np.where(det > 1e-12, -(hbb * ga - hab * gb) / det, -ga / haa)
        db = np.where(det > 1e-12, -(haa * gb - hab * ga) / det, 0.0)
        at_bound = ((b <= 0) & (db < 0)) | ((b >= SLOPE_MAX) & (db > 0))
        da, db = np.where(at_bound, -ga / haa, da), np.where(at_bound, 0.0, db)  # 1-D step along a
        t = np.ones(R)
        for _ in range(30):  # backtracking: never increase the objective
            an, bn = a + t * da, np.clip(b + t * db, 0.0, SLOPE_MAX)
            fn = _nll(an, bn, x, k, n)
            worse = fn > f + 1e-12
            if not worse.any():
                break
            t = np.where(worse, t / 2, t)
        keep = fn <= f + 1e-12
        a, b = np.where(keep, an, a), np.where(keep, bn, b)
        done = np.abs(f - np.where(keep, fn, f)) < 1e-10
        f = np.where(keep, fn, f)
        if done.all() and np.all(np.abs(ga) < 1e-6):
            break
    return a, b


def _crossing(a, b, target: float, c: float) -> np.ndarray:
    """Magnitude where the fitted curves reach the target (``inf`` for a flat curve below it)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        m = np.exp(c + (logit(target) - a) / b)
    return np.where(b > 0, m, np.where(expit(a) < target, np.inf, 0.0))


def minimum_detectable(
    cells: pd.DataFrame,
    target: float = 0.95,
    by: Sequence[str] = ("fault_sensor", "fault_type"),
    level: float = 0.95,
    method: str = "wilson",
    min_n: int = 1,
    n_boot: int = 1000,
    seed: int = 0,
) -> pd.DataFrame:
    """Minimum detectable fault per group and sign of the magnitude, from a logistic fit.

    Parameters
    ----------
    cells : DataFrame
        One row per magnitude: the ``by`` columns, ``magnitude`` (signed), ``detected`` (count) and
        ``n`` (evaluable faulty realizations).
    target : float
        Required detection probability.
    by : sequence of str
        Grouping columns (the sign of ``magnitude`` is always added).
    level : float
        Level of the bootstrap interval.
    method : str
        Unused (kept for callers of the grid version).
    min_n : int
        Cells with fewer evaluable flights are not used (listed in ``excluded``).
    n_boot, seed
        Bootstrap replicates and seed.

    Returns
    -------
    DataFrame
        Per group: ``sign`` (+1 / −1), ``target``, ``mdf`` (|magnitude| where the fitted curve reaches
        the target; NaN when the crossing lies outside the grid's magnitude range), ``mdf_lo`` /
        ``mdf_hi`` (parametric-bootstrap percentile interval at ``level``; ``inf`` when more than the tail share
        of replicates never reach the target on the grid, 0 when they reach it below the grid),
        ``status`` ("fitted", "above grid", "below grid", "never detected", "no usable cells"),
        ``a``, ``b``, ``c`` (the curve: ``logit P = a + b (log|m| − c)``), ``fit_p`` (deviance
        goodness of fit, χ² with cells − 2 degrees of freedom; NaN with 2 cells), ``cells_used``,
        ``excluded`` (cells left out, e.g. ``"1.5 (2/96)"``), ``grid_mdf`` (the smallest used grid
        magnitude from which the *observed* rate stays ≥ target at every larger used magnitude -- a
        grid reading without an interval), ``min_magnitude``, ``max_magnitude``.
    """
    if not 0.0 < target < 1.0:
        raise ConfigError(f"target: detection-rate target must be in (0, 1), got {target}")
    if not 0.0 < level < 1.0:
        raise ConfigError(f"level: must be in (0, 1), got {level}")
    rows = []
    by = list(by)
    cells = cells.assign(sign=np.where(cells["magnitude"].to_numpy(float) < 0, -1, 1))
    for key, g in cells.groupby(by + ["sign"], sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        rows.append(_group_mdf(dict(zip(by + ["sign"], key)), g, target, level, min_n, n_boot, seed))
    return pd.DataFrame(rows)


def _group_mdf(
    keys: dict, g: pd.DataFrame, target: float, level: float, min_n: int, n_boot: int, seed: int
) -> dict:
    """The row of one group and sign (``keys``): its usable cells, the grid reading and the fitted curve."""
    g = g.assign(_m=g["magnitude"].abs()).sort_values("_m")
    n_all = g["n"].to_numpy(float)
    use = (n_all >= max(1, min_n)) & (g["_m"].to_numpy(float) > 0)
    excluded = ", ".join(f"{m:g} ({int(nn)} evaluable)" for m, nn in zip(g["_m"][~use], n_all[~use]))
    m = g["_m"].to_numpy(float)[use]
    k = g["detected"].to_numpy(float)[use]
    n = n_all[use]
    row = keys | {
        "target": target,
        "mdf": math.nan,
        "mdf_lo": math.nan,
        "mdf_hi": math.nan,
        "status": "",
        "a": math.nan,
        "b": math.nan,
        "c": math.nan,
        "fit_p": math.nan,
        "cells_used": int(use.sum()),
        "excluded": excluded,
        "grid_mdf": math.nan,
        "min_magnitude": float(m.min()) if m.size else math.nan,
        "max_magnitude": float(m.max()) if m.size else math.nan,
    }
    if m.size:
        ok = k / n >= target
        tail = np.flip(np.cumprod(np.flip(ok.astype(int)))).astype(bool)
        row["grid_mdf"] = float(m[np.argmax(tail)]) if tail.any() else math.nan
    if m.size == 0:
        row["status"] = "no usable cells"
    elif k.sum() == 0:
        row["status"] = "never detected"
    elif np.unique(m).size < 2 or k.sum() == n.sum():
        # one magnitude, or every flight detected: no curve to fit
        row["status"] = "below grid" if np.all(k / n >= target) else "above grid"
    else:
        row.update(_fitted_mdf(m, k, n, target, level, n_boot, seed))
    return row


def _fitted_mdf(
    m: np.ndarray, k: np.ndarray, n: np.ndarray, target: float, level: float, n_boot: int, seed: int
) -> dict:
    """The logistic curve through ``k`` of ``n`` detected at magnitudes ``m``: its crossing of the target,
    the parametric-bootstrap interval, the goodness of fit and the status."""
    x = np.log(m)
    c = float(x.mean())
    a, b = (float(v[0]) for v in fit_logistic(x - c, k, n))
    raw = float(_crossing(a, b, target, c))
    p_fit = expit(a + b * (x - c))
    with np.errstate(divide="ignore", invalid="ignore"):
        dev = 2 * np.sum(
            np.where(k > 0, k * np.log(k / (n * p_fit)), 0)
            + np.where(n - k > 0, (n - k) * np.log((n - k) / (n * (1 - p_fit))), 0)
        )
    df = m.size - 2
    rng = np.random.default_rng(seed)
    kb = rng.binomial(n.astype(int)[None, :], p_fit[None, :], size=(n_boot, m.size)).astype(float)
    boot = _crossing(*fit_logistic(x - c, kb, n, start=(a, b)), target, c)
    tot = kb.sum(1)
    boot = np.where(
        tot == 0, np.inf, np.where(tot == n.sum(), 0.0, boot)
    )  # no curve: all missed / all detected
    boot = np.where(boot > m.max(), math.inf, np.where(boot < m.min(), 0.0, boot))
    q = (1 - level) / 2
    lo, hi = np.quantile(boot, [q, 1 - q], method="inverted_cdf")
    row: dict[str, Any] = dict(
        a=a,
        b=b,
        c=c,
        mdf_lo=float(lo),
        mdf_hi=float(hi),
        fit_p=float(_st.chi2.sf(dev, df)) if df > 0 else math.nan,
    )
    bracket = _separated(m, k, n, target)
    if raw > m.max():
        row["status"] = "above grid"
    elif raw < m.min():
        row["status"] = "below grid"
    elif bracket is not None:  # separation: the data bracket the crossing, no finer
        row.update(status="between grid points", mdf=math.nan, mdf_lo=bracket[0], mdf_hi=bracket[1])
    else:
        row.update(status="fitted", mdf=raw)
    return row
