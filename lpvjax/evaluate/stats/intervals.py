"""Confidence intervals of Monte Carlo rates: proportions (Wilson, Clopper–Pearson) and Poisson rates.

Conventions: :mod:`lpvjax.evaluate.stats`.
"""

from __future__ import annotations

import numpy as np
from scipy import stats as _st

from ...errors import ConfigError

__all__ = [
    "wilson_interval",
    "clopper_pearson_interval",
    "proportion_interval",
    "poisson_rate_interval",
    "check_level",
    "normal_quantile",
    "check_counts",
    "whole_counts",
    "interval_method",
]

_METHODS = ("wilson", "clopper-pearson")


def check_level(level: float) -> float:
    """``level`` as a float in (0, 1), else a ConfigError naming ``level``."""
    level = float(level)
    if not 0.0 < level < 1.0:
        raise ConfigError(f"level: confidence level must be in (0, 1), got {level}")
    return level


def normal_quantile(level: float) -> float:
    """The standard normal quantile ``z`` of a two-sided ``level`` (1.96 at 0.95)."""
    return float(_st.norm.ppf(0.5 + check_level(level) / 2.0))


def check_counts(k, n) -> tuple[np.ndarray, np.ndarray]:
    """Successes ``k`` and trials ``n`` as float arrays, checked finite with ``0 <= k <= n``, else a ConfigError."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(n))):
        raise ConfigError("counts: k and n must be finite numbers (got NaN or inf)")
    if np.any(n < 0) or np.any(k < 0) or np.any(k > n):
        raise ConfigError("counts: need 0 <= k <= n for a proportion interval")
    return k, n


def whole_counts(v, name: str) -> np.ndarray:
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
    k, n = check_counts(k, n)
    z = normal_quantile(level)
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
    k, n = check_counts(k, n)
    a = 1.0 - check_level(level)
    with np.errstate(invalid="ignore"):
        lo = np.where(k > 0, _st.beta.ppf(a / 2.0, np.maximum(k, 1e-300), n - k + 1.0), 0.0)
        hi = np.where(k < n, _st.beta.ppf(1.0 - a / 2.0, k + 1.0, np.maximum(n - k, 1e-300)), 1.0)
    lo = np.where(n > 0, lo, 0.0)
    hi = np.where(n > 0, hi, 1.0)
    return lo[()], hi[()]


def interval_method(method: str) -> str:
    """The proportion-interval method ``method`` names (``"cp"``, ``"exact"``: Clopper–Pearson), else a
    ConfigError listing the methods."""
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
    fn = wilson_interval if interval_method(method) == "wilson" else clopper_pearson_interval
    lo, hi = fn(k, n, level)
    k_, n_ = check_counts(k, n)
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
    a = 1.0 - check_level(level)
    c = whole_counts(count, "count")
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
