"""Paired comparisons on common random numbers: McNemar, the sign-flip test, the paired bootstrap, Mann–Whitney.

Conventions: :mod:`lpvjax.evaluate.stats`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from ...checks import check_int
from ...errors import ConfigError
from . import resampling as _rs  # _rs._BLOCK read at call time (tests shrink it)
from .intervals import check_level, whole_counts
from .resampling import MIN_BOOT, as_statistic, bootstrap_ci, rounding_tol

__all__ = ["McNemarResult", "mcnemar", "mcnemar_counts", "mann_whitney", "sign_flip_test", "paired_bootstrap"]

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
    b, c = (int(v) for v in (whole_counts(b, "mcnemar: b"), whole_counts(c, "mcnemar: c")))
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
        raise ConfigError(
            f"mcnemar: outcomes {name} must be booleans or 0/1 (got NaN, missing or other values)"
        )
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


def sign_flip_test(
    d, stat: Callable | str = "median", n_perm: int = 2000, seed: int = 0, exact_upto: int = 16
) -> float:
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
    f = as_statistic(stat)
    obs = abs(float(f(d, axis=-1)))
    tol = rounding_tol(np.append(d, obs))
    rows = max(1, _rs._BLOCK // n)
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
    x,
    y,
    stat: Callable | str = "median",
    level: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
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
    level = check_level(level)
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
    return {
        "n_pairs": int(d.size),
        "estimate": est,
        "lo": lo,
        "hi": hi,
        "pvalue": p,
        "test": "sign-flip exact" if exact else "sign-flip monte carlo",
    }
