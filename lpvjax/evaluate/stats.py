"""Statistics for Monte Carlo rates, delays and paired comparisons.

Everything here is plain NumPy/SciPy and independent of the simulator, so it
can be checked against closed forms.  Conventions:

* ``level`` is the two-sided confidence level (default 0.95).
* Proportion intervals take counts ``k`` successes of ``n`` trials and are
  vectorised over arrays of counts.  With ``n == 0`` the interval is the
  uninformative ``[0, 1]`` and the point estimate is NaN.
* Bootstrap routines are seeded (``seed``) so that every reported interval is
  reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import stats as _st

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
    "paired_bootstrap",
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
    if np.any(n < 0) or np.any(k < 0) or np.any(k > n):
        raise ConfigError("counts: need 0 <= k <= n for a proportion interval")
    return k, n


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
    m = method.lower().replace("_", "-")
    if m in ("cp", "exact"):
        m = "clopper-pearson"
    if m not in _METHODS:
        raise ConfigError(f"interval: unknown method {method!r}; use one of {', '.join(_METHODS)}")
    fn = wilson_interval if m == "wilson" else clopper_pearson_interval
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
        Number of events.
    exposure : array_like
        Total exposure (e.g. flight hours), > 0.
    level : float

    Returns
    -------
    rate, lo, hi : ndarray
    """
    c = np.asarray(count, dtype=float)
    t = np.asarray(exposure, dtype=float)
    a = 1.0 - _check_level(level)
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(c > 0, _st.chi2.ppf(a / 2.0, 2.0 * np.maximum(c, 1e-300)) / 2.0, 0.0) / t
        hi = _st.chi2.ppf(1.0 - a / 2.0, 2.0 * (c + 1.0)) / 2.0 / t
        rate = c / t
    return rate[()], lo[()], hi[()]


# ---------------------------------------------------------------- bootstrap


def _as_stat(stat: Callable | str) -> Callable:
    if callable(stat):
        return stat
    table = {"mean": np.mean, "median": np.median,
             "p90": lambda x, axis=-1: np.quantile(x, 0.9, axis=axis)}
    if stat not in table:
        raise ConfigError(f"bootstrap: unknown statistic {stat!r}; use one of {', '.join(table)}")
    return table[stat]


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
        Number of resamples.
    seed : int
        Seed of the resampling generator.
    method : {"percentile", "bca"}
        BCa corrects bias and skewness (Efron 1987) using a jackknife
        estimate of the acceleration.

    Returns
    -------
    estimate, lo, hi : float
        NaN when the sample is empty; ``lo == hi == estimate`` with one value.
    """
    f = _as_stat(stat)
    level = _check_level(level)
    if method not in ("percentile", "bca"):
        raise ConfigError(f"bootstrap: unknown method {method!r}; use 'percentile' or 'bca'")
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan
    est = float(f(x, axis=-1))
    if n == 1 or np.all(x == x[0]):
        return est, est, est
    rng = np.random.default_rng(seed)
    boot = np.empty(n_boot)
    chunk = max(1, 2_000_000 // n)  # bounded memory for large samples
    for s in range(0, n_boot, chunk):
        m = min(chunk, n_boot - s)
        boot[s:s + m] = f(x[rng.integers(0, n, size=(m, n))], axis=-1)
    a = 1.0 - level
    if method == "percentile":
        lo, hi = np.quantile(boot, [a / 2.0, 1.0 - a / 2.0])
        return est, float(lo), float(hi)
    # BCa: bias correction z0 (ties counted half) and jackknife acceleration
    prop = (np.sum(boot < est) + 0.5 * np.sum(boot == est)) / n_boot
    prop = min(max(prop, 1.0 / (n_boot + 1)), n_boot / (n_boot + 1.0))
    z0 = _st.norm.ppf(prop)
    jack = np.empty(n)
    rows = max(1, 2_000_000 // n)
    for s in range(0, n, rows):
        idx = np.arange(s, min(n, s + rows))
        loo = np.array([np.delete(x, i) for i in idx])
        jack[idx] = f(loo, axis=-1)
    d = jack.mean() - jack
    den = 6.0 * np.sum(d * d) ** 1.5
    acc = float(np.sum(d ** 3) / den) if den > 0 else 0.0
    zq = _st.norm.ppf([a / 2.0, 1.0 - a / 2.0])
    adj = _st.norm.cdf(z0 + (z0 + zq) / (1.0 - acc * (z0 + zq)))
    lo, hi = np.quantile(boot, adj)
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
        Discordant pairs (A only, B only).
    exact_below : int
        Use the exact binomial test when ``b + c < exact_below`` (the
        chi-square approximation is poor for few discordant pairs).

    Returns
    -------
    McNemarResult
    """
    b, c = int(b), int(c)
    if b < 0 or c < 0:
        raise ConfigError("mcnemar: discordant counts must be >= 0")
    m = b + c
    if m == 0:
        return McNemarResult(b, c, 0.0, 1.0, "exact")
    if m < exact_below:
        p = min(1.0, 2.0 * float(_st.binom.cdf(min(b, c), m, 0.5)))
        return McNemarResult(b, c, float(min(b, c)), p, "exact")
    chi = (abs(b - c) - 1.0) ** 2 / m
    return McNemarResult(b, c, float(chi), float(_st.chi2.sf(chi, 1)), "chi2-cc")


def mcnemar(a, b, exact_below: int = 25) -> McNemarResult:
    """McNemar's test for two paired boolean outcome vectors (same seeds).

    Parameters
    ----------
    a, b : array_like of bool
        Outcome of each realization under A and under B (same length, same
        order of realizations).
    exact_below : int
        See :func:`mcnemar_counts`.
    """
    a = np.asarray(a, dtype=bool)
    b = np.asarray(b, dtype=bool)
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


def paired_bootstrap(
    x, y, stat: Callable | str = "median", level: float = 0.95, n_boot: int = 2000, seed: int = 0
) -> dict:
    """Paired bootstrap of ``stat(x - y)`` over pairs where both are finite.

    Parameters
    ----------
    x, y : array_like
        Paired values (e.g. detection delays of the same realizations under
        two designs); pairs with a NaN on either side are dropped.
    stat, level, n_boot, seed
        As in :func:`bootstrap_ci`.

    Returns
    -------
    dict
        ``estimate``, ``lo``, ``hi``, ``pvalue`` (two-sided, from the
        bootstrap distribution's mass on either side of 0) and ``n_pairs``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ConfigError(f"paired_bootstrap: samples differ in length ({x.size} vs {y.size})")
    ok = np.isfinite(x) & np.isfinite(y)
    d = x[ok] - y[ok]
    out = {"n_pairs": int(d.size)}
    if d.size == 0:
        return out | {"estimate": math.nan, "lo": math.nan, "hi": math.nan, "pvalue": math.nan}
    f = _as_stat(stat)
    est = float(f(d, axis=-1))
    if np.all(d == d[0]):
        return out | {"estimate": est, "lo": est, "hi": est, "pvalue": 1.0 if est == 0 else 0.0}
    rng = np.random.default_rng(seed)
    boot = f(d[rng.integers(0, d.size, size=(n_boot, d.size))], axis=-1)
    a = 1.0 - _check_level(level)
    lo, hi = np.quantile(boot, [a / 2.0, 1.0 - a / 2.0])
    p = min(1.0, 2.0 * min((np.sum(boot <= 0) + 1) / (n_boot + 1), (np.sum(boot >= 0) + 1) / (n_boot + 1)))
    return out | {"estimate": est, "lo": float(lo), "hi": float(hi), "pvalue": float(p)}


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


def n_for_zero_events(rate: float, level: float = 0.95) -> int:
    """Realizations needed so that zero events bound the rate below ``rate``.

    With 0 events in ``n`` trials the one-sided exact upper bound is
    ``1 - (1 - level)^(1/n)`` ("rule of three" ≈ 3/n at 95 %).
    """
    if not 0.0 < rate < 1.0:
        raise ConfigError(f"rate: must be in (0, 1), got {rate}")
    _check_level(level)
    return int(math.ceil(math.log(1.0 - level) / math.log1p(-rate)))


@dataclass(frozen=True)
class ClaimCheck:
    """Whether a cell's realizations support a claim about its rate.

    ``verdict`` is ``"supported"`` (the whole interval is on the claimed
    side), ``"refuted"`` (the whole interval is on the other side) or
    ``"too few realizations"``; ``n_needed`` estimates how many realizations
    would settle it if the observed rate held (0 when settled, -1 when the
    observed rate equals the target).
    """

    claim: str
    verdict: str
    estimate: float
    lo: float
    hi: float
    n: int
    n_needed: int
    message: str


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
    level, method
        Interval settings.

    Returns
    -------
    ClaimCheck
    """
    if direction not in ("at_least", "at_most"):
        raise ConfigError(f"direction: use 'at_least' or 'at_most', got {direction!r}")
    if not 0.0 < target < 1.0:
        raise ConfigError(f"target: must be in (0, 1), got {target}")
    p, lo, hi = (float(v) for v in proportion_interval(k, n, level, method))
    sym = ">=" if direction == "at_least" else "<="
    claim = f"rate {sym} {target:g}"
    good = lo >= target if direction == "at_least" else hi <= target
    bad = hi < target if direction == "at_least" else lo > target
    if good or bad:
        verdict, need = ("supported" if good else "refuted"), 0
    else:
        verdict = "too few realizations"
        need = -1
        if n > 0 and p != target:
            # grow n at the observed rate until the interval clears the target
            m = max(int(n), 1)
            while m < 10_000_000:
                _, l2, h2 = proportion_interval(p * m, m, level, method)
                if (p > target and l2 >= target) or (p < target and h2 <= target):
                    break
                m = int(math.ceil(m * 1.25)) + 1
            need = m
    msg = (f"{claim}: {verdict} (estimate {p:.4g}, {level:.0%} CI [{lo:.4g}, {hi:.4g}], n={n}"
           + (f"; about {need} realizations needed)" if need > 0 else ")"))
    return ClaimCheck(claim, verdict, p, lo, hi, int(n), int(need), msg)
