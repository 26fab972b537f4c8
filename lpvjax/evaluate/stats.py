"""Statistics for Monte Carlo rates, delays and paired comparisons.

Everything here is plain NumPy/SciPy and independent of the simulator, so it
can be checked against closed forms.  Conventions:

* ``level`` is the two-sided confidence level (default 0.95), except for
  one-sided claims (:func:`one_sided_bounds`, :func:`assess_claim`,
  :func:`n_for_zero_events`), where each bound holds at ``level``.
* Proportion intervals take counts ``k`` successes of ``n`` trials and are
  vectorised over arrays of counts (``k`` may be fractional when planning at
  an anticipated rate; NaN or infinite counts raise).  With ``n == 0`` the
  interval is the uninformative ``[0, 1]`` and the point estimate is NaN.
* Event counts (Poisson, McNemar) must be whole numbers >= 0; invalid input
  raises :class:`~lpvjax.errors.ConfigError`.
* Bootstrap routines are seeded (``seed``) so that every reported interval is
  reproducible, take at least :data:`MIN_BOOT` resamples and resample in
  blocks of bounded memory; a sample without spread (fewer than 2 values,
  or all equal) gets NaN bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import stats as _st

from ..checks import check_int
from ..errors import ConfigError

__all__ = [
    "wilson_interval",
    "clopper_pearson_interval",
    "proportion_interval",
    "poisson_rate_interval",
    "bootstrap_ci",
    "McNemarResult",
    "mcnemar",
    "mcnemar_counts",
    "mann_whitney",
    "sign_flip_test",
    "paired_bootstrap",
    "jackknife",
    "MIN_BOOT",
    "one_sided_bounds",
    "n_for_width",
    "n_for_zero_events",
    "ClaimCheck",
    "assess_claim",
]

_METHODS = ("wilson", "clopper-pearson")


def _check_level(level: float) -> float:
    level = float(level)
    if not 0.0 < level < 1.0:
        raise ConfigError(f"level: confidence level must be in (0, 1), got {level}")
    return level


def _z(level: float) -> float:
    return float(_st.norm.ppf(0.5 + _check_level(level) / 2.0))


def _counts(k, n) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(n))):
        raise ConfigError("counts: k and n must be finite numbers (got NaN or inf)")
    if np.any(n < 0) or np.any(k < 0) or np.any(k > n):
        raise ConfigError("counts: need 0 <= k <= n for a proportion interval")
    return k, n


def _whole(v, name: str) -> np.ndarray:
    """``v`` as a float array of whole numbers >= 0, else a ConfigError naming ``name``."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a whole count >= 0, got {v!r}") from None
    bad = ~np.isfinite(a) | (a < 0) | (a != np.round(a))
    if np.any(bad):
        raise ConfigError(f"{name}: must be a whole count >= 0, got {float(a[bad].ravel()[0])!r}")
    return a


def wilson_interval(k, n, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval for a binomial proportion.

    Parameters
    ----------
    k, n : array_like
        Successes and trials (broadcast together).
    level : float
        Two-sided confidence level.

    Returns
    -------
    lo, hi : ndarray
        Interval bounds (``[0, 1]`` where ``n == 0``).
    """
    k, n = _counts(k, n)
    z = _z(level)
    with np.errstate(invalid="ignore", divide="ignore"):
        denom = n + z * z
        centre = (k + z * z / 2.0) / denom
        half = z / denom * np.sqrt(np.where(n > 0, k * (n - k) / np.where(n > 0, n, 1.0), 0.0) + z * z / 4.0)
        lo = np.where(n > 0, np.clip(centre - half, 0.0, 1.0), 0.0)
        hi = np.where(n > 0, np.clip(centre + half, 0.0, 1.0), 1.0)
    # exact at the edges (rounding can leave 1e-17 instead of 0)
    lo = np.where(k == 0, 0.0, lo)
    hi = np.where(k == n, 1.0, hi)
    return lo[()], hi[()]


def clopper_pearson_interval(k, n, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Exact (Clopper–Pearson) binomial interval from beta quantiles.

    Parameters
    ----------
    k, n : array_like
        Successes and trials.
    level : float
        Two-sided confidence level.

    Returns
    -------
    lo, hi : ndarray
    """
    k, n = _counts(k, n)
    a = 1.0 - _check_level(level)
    with np.errstate(invalid="ignore"):
        lo = np.where(k > 0, _st.beta.ppf(a / 2.0, np.maximum(k, 1e-300), n - k + 1.0), 0.0)
        hi = np.where(k < n, _st.beta.ppf(1.0 - a / 2.0, k + 1.0, np.maximum(n - k, 1e-300)), 1.0)
    lo = np.where(n > 0, lo, 0.0)
    hi = np.where(n > 0, hi, 1.0)
    return lo[()], hi[()]


def _norm_method(method: str) -> str:
    m = str(method).lower().replace("_", "-")
    if m in ("cp", "exact"):
        m = "clopper-pearson"
    if m not in _METHODS:
        raise ConfigError(f"interval: unknown method {method!r}; use one of {', '.join(_METHODS)}")
    return m


def proportion_interval(k, n, level: float = 0.95, method: str = "wilson"):
    """Point estimate and interval of a proportion.

    Parameters
    ----------
    k, n : array_like
    level : float
    method : {"wilson", "clopper-pearson"}

    Returns
    -------
    p, lo, hi : ndarray
        ``p = k / n`` (NaN where ``n == 0``) and the bounds.
    """
    fn = wilson_interval if _norm_method(method) == "wilson" else clopper_pearson_interval
    lo, hi = fn(k, n, level)
    k_, n_ = _counts(k, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n_ > 0, k_ / np.where(n_ > 0, n_, 1.0), np.nan)
    return p[()], lo, hi


def poisson_rate_interval(count, exposure, level: float = 0.95):
    """Rate of events per unit exposure with the exact (Garwood) interval.

    Parameters
    ----------
    count : array_like
        Number of events: whole numbers >= 0.
    exposure : array_like
        Total exposure (e.g. flight hours): finite and >= 0.  Zero exposure
        is allowed only with zero events and gives a NaN rate with the
        uninformative interval ``[0, inf)``.
    level : float

    Returns
    -------
    rate, lo, hi : ndarray

    Raises
    ------
    ConfigError
        Negative, NaN, infinite or non-integer counts; negative, NaN or
        infinite exposure; events with zero exposure.
    """
    a = 1.0 - _check_level(level)
    c = _whole(count, "count")
    try:
        t = np.asarray(exposure, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"exposure: must be a finite number >= 0, got {exposure!r}") from None
    bad = ~np.isfinite(t) | (t < 0)
    if np.any(bad):
        raise ConfigError(f"exposure: must be a finite number >= 0, got {float(t[bad].ravel()[0])!r}")
    c, t = np.broadcast_arrays(c, t)
    if np.any((t == 0) & (c > 0)):
        raise ConfigError("exposure: events with zero exposure; give the exposure the events occurred in")
    pos = t > 0
    ts = np.where(pos, t, 1.0)
    lo = np.where(c > 0, _st.chi2.ppf(a / 2.0, 2.0 * np.maximum(c, 1.0)) / 2.0, 0.0) / ts
    hi = _st.chi2.ppf(1.0 - a / 2.0, 2.0 * (c + 1.0)) / 2.0 / ts
    rate = np.where(pos, c / ts, np.nan)
    return rate[()], np.where(pos, lo, 0.0)[()], np.where(pos, hi, np.inf)[()]


# ---------------------------------------------------------------- bootstrap

#: Fewest resamples accepted: below it the percentile interval is mostly noise.
MIN_BOOT = 100
_BLOCK = 2_000_000  # values per resampling block: bounded memory for any sample size
_MAX_GROUPS = 1000  # grouped jackknife for generic statistics beyond this many values
_QUANTILES = {"median": 0.5, "p90": 0.9}


def _as_stat(stat: Callable | str) -> Callable:
    if callable(stat):
        return stat
    table = {"mean": np.mean, "median": np.median,
             "p90": lambda x, axis=-1: np.quantile(x, 0.9, axis=axis)}
    if stat not in table:
        raise ConfigError(f"bootstrap: unknown statistic {stat!r}; use one of {', '.join(table)}")
    return table[stat]


def _tol(v: np.ndarray) -> float:
    # equality up to summation rounding (resampled means add the same values in another order)
    return 1e-9 * float(np.max(np.abs(v))) if v.size else 0.0


def _resampled(x: np.ndarray, f: Callable, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``n_boot`` bootstrap replicates of ``f``, drawn in blocks of at most ``_BLOCK`` values."""
    n = x.size
    boot = np.empty(n_boot)
    rows = max(1, _BLOCK // n)
    for s in range(0, n_boot, rows):
        m = min(rows, n_boot - s)
        boot[s:s + m] = f(x[rng.integers(0, n, size=(m, n))], axis=-1)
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
    f = _as_stat(stat)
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
    f = _as_stat(stat)
    level = _check_level(level)
    n_boot = check_int(n_boot, "n_boot", MIN_BOOT)
    if method not in ("percentile", "bca"):
        raise ConfigError(f"bootstrap: unknown method {method!r}; use 'percentile' or 'bca'")
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan
    est = float(f(x, axis=-1))
    if n < 2 or np.ptp(x) <= _tol(x):
        return est, math.nan, math.nan
    boot = _resampled(x, f, n_boot, np.random.default_rng(seed))
    a = 1.0 - level
    q = np.array([a / 2.0, 1.0 - a / 2.0])
    if method == "bca":
        tol = _tol(np.append(boot, est))
        prop = (np.sum(boot < est - tol) + 0.5 * np.sum(np.abs(boot - est) <= tol)) / n_boot
        prop = min(max(prop, 1.0 / (n_boot + 1)), n_boot / (n_boot + 1.0))
        z0 = _st.norm.ppf(prop)
        d = jackknife(x, stat)
        d = d.mean() - d
        den = 6.0 * np.sum(d * d) ** 1.5
        acc = float(np.sum(d ** 3) / den) if den > 0 else 0.0
        zq = _st.norm.ppf(q)
        q = _st.norm.cdf(z0 + (z0 + zq) / (1.0 - acc * (z0 + zq)))
    lo, hi = np.quantile(boot, q)
    return est, float(lo), float(hi)


# -------------------------------------------------------------- comparisons


@dataclass(frozen=True)
class McNemarResult:
    """Outcome of McNemar's test on paired binary outcomes.

    ``b``: A yes / B no, ``c``: A no / B yes; ``method`` is ``"exact"``
    (two-sided binomial on the discordant pairs) or ``"chi2-cc"``
    (chi-square with continuity correction).
    """

    b: int
    c: int
    statistic: float
    pvalue: float
    method: str


def mcnemar_counts(b: int, c: int, exact_below: int = 25) -> McNemarResult:
    """McNemar's test from the two discordant counts.

    Parameters
    ----------
    b, c : int
        Discordant pairs (A only, B only): whole numbers >= 0 (a
        non-integer or NaN count raises :class:`ConfigError`).
    exact_below : int
        Use the exact binomial test when ``b + c < exact_below`` (the
        chi-square approximation is poor for few discordant pairs).

    Returns
    -------
    McNemarResult
    """
    b, c = (int(v) for v in (_whole(b, "mcnemar: b"), _whole(c, "mcnemar: c")))
    m = b + c
    if m == 0:
        return McNemarResult(b, c, 0.0, 1.0, "exact")
    if m < exact_below:
        p = min(1.0, 2.0 * float(_st.binom.cdf(min(b, c), m, 0.5)))
        return McNemarResult(b, c, float(min(b, c)), p, "exact")
    chi = (abs(b - c) - 1.0) ** 2 / m
    return McNemarResult(b, c, float(chi), float(_st.chi2.sf(chi, 1)), "chi2-cc")


def _outcomes(v, name: str) -> np.ndarray:
    a = np.asarray(v)
    if a.dtype == bool:
        return a
    try:
        f = a.astype(float)
    except (TypeError, ValueError):
        f = np.array([np.nan])
    if not np.all((f == 0) | (f == 1)):
        raise ConfigError(f"mcnemar: outcomes {name} must be booleans or 0/1 (got NaN, missing or other values)")
    return f == 1


def mcnemar(a, b, exact_below: int = 25) -> McNemarResult:
    """McNemar's test for two paired boolean outcome vectors (same seeds).

    Parameters
    ----------
    a, b : array_like of bool
        Outcome of each realization under A and under B (same length, same
        order of realizations): booleans or 0/1; NaN, missing or other
        values raise :class:`ConfigError` (they are not outcomes).
    exact_below : int
        See :func:`mcnemar_counts`.
    """
    a, b = _outcomes(a, "a"), _outcomes(b, "b")
    if a.shape != b.shape:
        raise ConfigError(f"mcnemar: paired outcomes differ in length ({a.size} vs {b.size})")
    return mcnemar_counts(int(np.sum(a & ~b)), int(np.sum(~a & b)), exact_below)


def mann_whitney(x, y) -> tuple[float, float]:
    """Two-sided Mann–Whitney U test of two independent samples (NaNs dropped).

    Returns
    -------
    U, pvalue : float
        NaN when either sample is empty.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size == 0 or y.size == 0:
        return math.nan, math.nan
    r = _st.mannwhitneyu(x, y, alternative="two-sided")
    return float(r.statistic), float(r.pvalue)


def sign_flip_test(d, stat: Callable | str = "median", n_perm: int = 2000, seed: int = 0,
                   exact_upto: int = 16) -> float:
    """Two-sided sign-flip (paired permutation) p-value of ``stat(d)`` against 0.

    Under the null hypothesis that the two members of each pair are
    exchangeable (no difference between A and B on the same seed), each
    difference is as likely to be ``+d_i`` as ``-d_i``; the p-value is the
    share of sign patterns with ``|stat|`` at least the observed one.

    Parameters
    ----------
    d : array_like
        Paired differences (finite).
    stat : callable or {"mean", "median", "p90"}
        As in :func:`bootstrap_ci`.
    n_perm : int
        Random sign patterns when ``d.size > exact_upto`` (at least
        :data:`MIN_BOOT`); the Monte Carlo p-value ``(1 + hits) / (1 + n_perm)``
        is valid for any ``n_perm``.
    seed : int
    exact_upto : int
        Up to this many pairs every one of the ``2^n`` sign patterns is
        enumerated (exact test).

    Returns
    -------
    float
        p-value in (0, 1]; NaN with fewer than 2 differences.  Its type-I
        error is at most the nominal level for any ``n`` (exactly so for the
        enumerated test; with 3 pairs no p-value is below 0.25).
    """
    d = np.asarray(d, dtype=float).ravel()
    if not np.all(np.isfinite(d)):
        raise ConfigError("sign_flip_test: differences must be finite (drop incomplete pairs first)")
    n = d.size
    if n < 2:
        return math.nan
    f = _as_stat(stat)
    obs = abs(float(f(d, axis=-1)))
    tol = _tol(np.append(d, obs))
    rows = max(1, _BLOCK // n)
    hits = 0
    if n <= exact_upto:
        total = 1 << n
        bits = 1 << np.arange(n)
        for s in range(0, total, rows):
            codes = np.arange(s, min(total, s + rows))[:, None]
            signs = np.where(codes & bits, -1.0, 1.0)
            hits += int(np.sum(np.abs(f(signs * d, axis=-1)) >= obs - tol))
        return hits / total
    n_perm = check_int(n_perm, "n_perm", MIN_BOOT)
    rng = np.random.default_rng(seed)
    for s in range(0, n_perm, rows):
        m = min(rows, n_perm - s)
        signs = np.where(rng.random((m, n)) < 0.5, -1.0, 1.0)
        hits += int(np.sum(np.abs(f(signs * d, axis=-1)) >= obs - tol))
    return (1 + hits) / (1 + n_perm)


def paired_bootstrap(
    x, y, stat: Callable | str = "median", level: float = 0.95, n_boot: int = 2000, seed: int = 0,
    n_perm: int | None = None,
) -> dict:
    """Paired comparison of ``stat(x - y)`` over pairs where both are finite.

    Parameters
    ----------
    x, y : array_like
        Paired values (e.g. detection delays of the same realizations under
        two designs); pairs with a NaN on either side are dropped.
    stat, level, n_boot, seed
        As in :func:`bootstrap_ci` (the interval is its percentile bootstrap
        of the differences, resampled in bounded-memory blocks).
    n_perm : int, optional
        Random sign patterns of the test (default ``n_boot``); see
        :func:`sign_flip_test`.

    Returns
    -------
    dict
        ``estimate``, ``lo``, ``hi``, ``pvalue`` (two-sided,
        :func:`sign_flip_test`: exact enumeration up to 16 pairs, Monte
        Carlo beyond), ``test`` and ``n_pairs``.  With fewer than 2 pairs
        the bounds and the p-value are NaN (one pair carries no evidence of
        a difference); the estimate is kept with one pair.
    """
    level = _check_level(level)
    n_boot = check_int(n_boot, "n_boot", MIN_BOOT)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ConfigError(f"paired_bootstrap: samples differ in length ({x.size} vs {y.size})")
    ok = np.isfinite(x) & np.isfinite(y)
    d = x[ok] - y[ok]
    est, lo, hi = bootstrap_ci(d, stat, level, n_boot, seed)
    exact = d.size <= 16
    p = sign_flip_test(d, stat, n_boot if n_perm is None else n_perm, seed + 1)
    return {"n_pairs": int(d.size), "estimate": est, "lo": lo, "hi": hi, "pvalue": p,
            "test": "sign-flip exact" if exact else "sign-flip monte carlo"}


# ----------------------------------------------------------------- planning


def _width(n: int, p: float, level: float, method: str) -> float:
    _, lo, hi = proportion_interval(p * n, n, level, method)
    return float(hi - lo)


def n_for_width(width: float, p: float = 0.5, level: float = 0.95, method: str = "wilson") -> int:
    """Smallest number of realizations whose interval is no wider than ``width``.

    Parameters
    ----------
    width : float
        Target full width ``hi - lo`` in (0, 1).
    p : float
        Anticipated proportion (0.5 is the worst case).
    level, method
        As in :func:`proportion_interval`.

    Returns
    -------
    int
    """
    if not 0.0 < width < 1.0:
        raise ConfigError(f"width: target interval width must be in (0, 1), got {width}")
    if not 0.0 <= p <= 1.0:
        raise ConfigError(f"p: anticipated proportion must be in [0, 1], got {p}")
    z = _z(level)
    # Wald guess as upper bracket, then bisection (width decreases with n at fixed p)
    hi = max(4, int(math.ceil(4 * z * z * max(p * (1 - p), 0.25 / 16) / width ** 2 + 4 * z * z / width)))
    while _width(hi, p, level, method) > width:
        hi *= 2
    lo = 1
    while lo < hi:
        mid = (lo + hi) // 2
        if _width(mid, p, level, method) <= width:
            hi = mid
        else:
            lo = mid + 1
    return int(lo)


def one_sided_bounds(k, n, level: float = 0.95, method: str = "wilson") -> tuple[np.ndarray, np.ndarray]:
    """One-sided lower and upper confidence bounds of a proportion, each at ``level``.

    Each bound alone holds with probability ``level`` (together they are the
    two-sided interval at ``2 level - 1``); this is the bound a one-sided
    claim such as "FAR <= target" is checked with.

    Parameters
    ----------
    k, n : array_like
    level : float
        One-sided level in (0.5, 1).
    method : {"wilson", "clopper-pearson"}
        With Clopper-Pearson and ``k = 0`` the upper bound is
        ``1 - (1 - level)^(1/n)`` (see :func:`n_for_zero_events`).

    Returns
    -------
    lower, upper : ndarray
    """
    level = _check_level(level)
    if level <= 0.5:
        raise ConfigError(f"level: a one-sided confidence level must be in (0.5, 1), got {level}")
    _, lo, hi = proportion_interval(k, n, 2.0 * level - 1.0, method)
    return lo, hi


def n_for_zero_events(rate: float, level: float = 0.95, method: str = "clopper-pearson") -> int:
    """Realizations needed so that zero events bound the rate at or below ``rate``.

    The smallest ``n`` whose one-sided upper bound (:func:`one_sided_bounds`)
    with ``0`` events is ``<= rate``.  Exact (Clopper-Pearson, the default):
    ``1 - (1 - level)^(1/n)`` ("rule of three" ≈ 3/n at 95 %); Wilson:
    ``z^2 / (n + z^2)``.  So ``assess_claim(0, n, rate, "at_most", level,
    method)`` is supported exactly from this ``n`` on.
    """
    if not 0.0 < rate < 1.0:
        raise ConfigError(f"rate: must be in (0, 1), got {rate}")
    level = _check_level(level)
    if _norm_method(method) == "wilson":
        z = float(_st.norm.ppf(level))
        n = max(1, int(math.ceil(z * z * (1.0 - rate) / rate)))
    else:
        n = max(1, int(math.ceil(math.log(1.0 - level) / math.log1p(-rate))))
    # guard the closed forms against rounding at the boundary
    while n > 1 and float(one_sided_bounds(0, n - 1, level, method)[1]) <= rate:
        n -= 1
    while float(one_sided_bounds(0, n, level, method)[1]) > rate:
        n += 1
    return n


@dataclass(frozen=True)
class ClaimCheck:
    """Whether a cell's realizations support a one-sided claim about its rate.

    ``lo`` and ``hi`` are one-sided bounds, each at the claim's ``level``
    (:func:`one_sided_bounds`).  ``verdict`` is ``"supported"`` (the bound
    on the claimed side clears the target: ``lo >= target`` for
    ``at_least``, ``hi <= target`` for ``at_most``), ``"refuted"`` (the
    other bound is strictly on the other side) or ``"too few
    realizations"``.  ``n_needed`` is how many realizations would settle it
    if the observed rate held (0 when settled, -1 when the observed rate
    equals the target or ``n = 0``); it has no cap.
    """

    claim: str
    verdict: str
    estimate: float
    lo: float
    hi: float
    n: int
    n_needed: int
    message: str


def _claim_verdict(lo: float, hi: float, target: float, direction: str) -> str:
    good = lo >= target if direction == "at_least" else hi <= target
    bad = hi < target if direction == "at_least" else lo > target
    return "supported" if good else ("refuted" if bad else "too few realizations")


def _n_to_settle(p: float, n: int, target: float, direction: str, level: float, method: str) -> int:
    """Smallest ``m > n`` whose one-sided bounds at the observed rate ``p`` settle the claim."""
    def settles(m: int) -> bool:
        lo, hi = one_sided_bounds(p * m, m, level, method)
        return _claim_verdict(float(lo), float(hi), target, direction) != "too few realizations"

    # Wilson's bounds are the roots of (p - t)^2 = z^2 t (1 - t) / m: closed form at t = target
    z = float(_st.norm.ppf(level))
    m0 = z * z * target * (1.0 - target) / (p - target) ** 2
    if m0 > 2.0 ** 52:  # beyond float resolution of the counts: the closed form itself
        return int(math.ceil(m0))
    lo, hi = int(n), max(int(n) + 1, int(math.ceil(m0)))
    while not settles(hi):  # Clopper-Pearson is wider: double until settled
        lo, hi = hi, 2 * hi
    while hi - lo > 1:  # settles(hi) and not settles(lo): bisect
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if settles(mid) else (mid, hi)
    return hi


def assess_claim(
    k: int, n: int, target: float, direction: str = "at_least", level: float = 0.95, method: str = "wilson"
) -> ClaimCheck:
    """Check a claim ``rate >= target`` (``"at_least"``) or ``rate <= target`` (``"at_most"``).

    Parameters
    ----------
    k, n : int
        Observed count and realizations.
    target : float
        Claimed bound in (0, 1).
    direction : {"at_least", "at_most"}
    level : float
        One-sided confidence level in (0.5, 1): a claim is supported when
        the one-sided bound at ``level`` clears the target (the convention of
        :func:`n_for_zero_events`: ``assess_claim(0, n_for_zero_events(r),
        r, "at_most", method="clopper-pearson")`` is supported, one fewer
        is not).
    method : {"wilson", "clopper-pearson"}

    Returns
    -------
    ClaimCheck
    """
    if direction not in ("at_least", "at_most"):
        raise ConfigError(f"direction: use 'at_least' or 'at_most', got {direction!r}")
    if not 0.0 < target < 1.0:
        raise ConfigError(f"target: must be in (0, 1), got {target}")
    k_, n_ = (float(v) for v in _counts(k, n))
    p = k_ / n_ if n_ > 0 else math.nan
    lo, hi = (float(v) for v in one_sided_bounds(k, n, level, method))
    sym = ">=" if direction == "at_least" else "<="
    claim = f"rate {sym} {target:g}"
    verdict = _claim_verdict(lo, hi, target, direction)
    need = 0
    if verdict == "too few realizations":
        need = _n_to_settle(p, int(n), target, direction, level, method) if n > 0 and p != target else -1
    msg = (f"{claim}: {verdict} (estimate {p:.4g}, one-sided {level:.0%} bounds [{lo:.4g}, {hi:.4g}], n={n}"
           + (f"; about {need} realizations needed)" if need > 0 else ")"))
    return ClaimCheck(claim, verdict, p, lo, hi, int(n), int(need), msg)
