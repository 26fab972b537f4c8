"""Seeded bootstrap intervals and the jackknife, resampling in blocks of bounded memory.

Conventions: :mod:`lpvjax.evaluate.stats`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import stats as _st

from ...checks import check_int
from ...errors import ConfigError
from .intervals import check_level

__all__ = ["bootstrap_ci", "jackknife", "MIN_BOOT", "as_statistic", "rounding_tol"]

# ---------------------------------------------------------------- bootstrap

#: Fewest resamples accepted: below it the percentile interval is mostly noise.
MIN_BOOT = 100
_BLOCK = 2_000_000  # values per resampling block: bounded memory for any sample size
_MAX_GROUPS = 1000  # grouped jackknife for generic statistics beyond this many values
_QUANTILES = {"median": 0.5, "p90": 0.9}


def as_statistic(stat: Callable | str) -> Callable:
    """``stat`` as a function ``f(x, axis=-1)``: itself when callable, else the named one (``"mean"``,
    ``"median"``, ``"p90"``); an unknown name is a ConfigError."""
    if callable(stat):
        return stat
    table = {"mean": np.mean, "median": np.median, "p90": lambda x, axis=-1: np.quantile(x, 0.9, axis=axis)}
    if stat not in table:
        raise ConfigError(f"bootstrap: unknown statistic {stat!r}; use one of {', '.join(table)}")
    return table[stat]


def rounding_tol(v: np.ndarray) -> float:
    """The tolerance below which two values of the sample ``v`` count as equal: summation rounding
    (resampled means add the same values in another order), ``1e-9`` of the largest magnitude."""
    return 1e-9 * float(np.max(np.abs(v))) if v.size else 0.0


def _resampled(x: np.ndarray, f: Callable, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``n_boot`` bootstrap replicates of ``f``, drawn in blocks of at most ``_BLOCK`` values."""
    n = x.size
    boot = np.empty(n_boot)
    rows = max(1, _BLOCK // n)
    for s in range(0, n_boot, rows):
        m = min(rows, n_boot - s)
        boot[s : s + m] = f(x[rng.integers(0, n, size=(m, n))], axis=-1)
    return boot


def _loo_quantile(s: np.ndarray, q: float) -> np.ndarray:
    """Leave-one-out linear (NumPy default) ``q``-quantiles of a sorted sample, one per left-out position, O(n)."""
    n = s.size
    h = q * (n - 2)  # position in the remaining n - 1 values
    i = int(math.floor(h))
    g = h - i
    i2 = min(i + 1, n - 2)
    j = np.arange(n)
    # the remaining sample's i-th value is s[i] if the left-out position j is above i, else s[i + 1]
    a = np.where(i < j, s[i], s[i + 1])
    b = np.where(i2 < j, s[i2], s[min(i2 + 1, n - 1)])
    return a + g * (b - a)


def jackknife(x, stat: Callable | str = "mean", max_groups: int = _MAX_GROUPS) -> np.ndarray:
    """Jackknife replicates of a statistic (the input of the BCa acceleration).

    Parameters
    ----------
    x : array_like
        1-D sample of at least 2 values.
    stat : callable or {"mean", "median", "p90"}
        As in :func:`bootstrap_ci`.
    max_groups : int
        Generic statistics with more values than this use a grouped
        (delete-d) jackknife: the sample is split into ``max_groups``
        interleaved groups and each is left out in turn.

    Returns
    -------
    ndarray
        Leave-one-out values (``n`` of them; for ``"median"``/``"p90"`` in
        sorted-sample order) or leave-one-group-out values.  Mean: O(n) from
        the total; median and quantiles: O(n log n) from the sorted sample;
        generic: O(n · min(n, max_groups)).
    """
    x = np.asarray(x, dtype=float).ravel()
    n = x.size
    if n < 2:
        raise ConfigError(f"jackknife: need at least 2 values, got {n}")
    if stat == "mean" or stat is np.mean:
        return (x.sum() - x) / (n - 1)
    q = _QUANTILES.get(stat) if isinstance(stat, str) else (0.5 if stat is np.median else None)
    if q is not None:
        return _loo_quantile(np.sort(x), q)
    f = as_statistic(stat)
    groups = min(n, check_int(max_groups, "max_groups", 2))
    if groups == n:  # exact leave-one-out, in blocks of bounded size
        out = np.empty(n)
        rows = max(1, _BLOCK // n)
        for s in range(0, n, rows):
            idx = np.arange(s, min(n, s + rows))
            keep = np.ones((idx.size, n), bool)
            keep[np.arange(idx.size), idx] = False
            out[idx] = f(np.broadcast_to(x, keep.shape)[keep].reshape(idx.size, n - 1), axis=-1)
        return out
    label = np.arange(n) % groups
    return np.array([float(f(x[label != g], axis=-1)) for g in range(groups)])


def bootstrap_ci(
    x,
    stat: Callable | str = "mean",
    level: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
    method: str = "percentile",
) -> tuple[float, float, float]:
    """Bootstrap confidence interval of a statistic of one sample.

    Parameters
    ----------
    x : array_like
        1-D sample; NaNs are dropped (e.g. "no detection").
    stat : callable or {"mean", "median", "p90"}
        ``stat(a, axis=-1)`` reducing the last axis.
    level : float
    n_boot : int
        Number of resamples, at least :data:`MIN_BOOT`; resampled in blocks
        of bounded memory.
    seed : int
        Seed of the resampling generator.
    method : {"percentile", "bca"}
        BCa corrects bias and skewness (Efron 1987): the bias correction
        counts replicates below the estimate (ties, up to rounding, count
        half) and the acceleration comes from :func:`jackknife` (O(n) for
        the mean, O(n log n) for the median and p90, grouped beyond
        1000 values for other statistics).

    Returns
    -------
    estimate, lo, hi : float
        All NaN when the sample is empty.  With fewer than 2 values, or
        when every value is the same (up to rounding), the estimate is kept
        and the bounds are NaN: the sample shows no spread, so the bootstrap
        cannot measure the uncertainty (a zero-width interval would claim
        certainty).

    Raises
    ------
    ConfigError
        Bad level, method, statistic or ``n_boot < MIN_BOOT``.
    """
    f = as_statistic(stat)
    level = check_level(level)
    n_boot = check_int(n_boot, "n_boot", MIN_BOOT)
    if method not in ("percentile", "bca"):
        raise ConfigError(f"bootstrap: unknown method {method!r}; use 'percentile' or 'bca'")
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan
    est = float(f(x, axis=-1))
    if n < 2 or np.ptp(x) <= rounding_tol(x):
        return est, math.nan, math.nan
    boot = _resampled(x, f, n_boot, np.random.default_rng(seed))
    a = 1.0 - level
    q = np.array([a / 2.0, 1.0 - a / 2.0])
    if method == "bca":
        tol = rounding_tol(np.append(boot, est))
        prop = (np.sum(boot < est - tol) + 0.5 * np.sum(np.abs(boot - est) <= tol)) / n_boot
        prop = min(max(prop, 1.0 / (n_boot + 1)), n_boot / (n_boot + 1.0))
        z0 = _st.norm.ppf(prop)
        d = jackknife(x, stat)
        d = d.mean() - d
        den = 6.0 * np.sum(d * d) ** 1.5
        acc = float(np.sum(d**3) / den) if den > 0 else 0.0
        zq = _st.norm.ppf(q)
        q = _st.norm.cdf(z0 + (z0 + zq) / (1.0 - acc * (z0 + zq)))
    lo, hi = np.quantile(boot, q)
    return est, float(lo), float(hi)
