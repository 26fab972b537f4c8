"""Planning and claims: one-sided bounds, sample sizes for an interval width or a zero-event claim, claim verdicts.

Conventions: :mod:`lpvjax.evaluate.stats`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from ...errors import ConfigError
from .intervals import check_counts, check_level, interval_method, normal_quantile, proportion_interval

__all__ = ["one_sided_bounds", "n_for_width", "n_for_zero_events", "ClaimCheck", "assess_claim"]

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
    z = normal_quantile(level)
    # Wald guess as upper bracket, then bisection (width decreases with n at fixed p)
    hi = max(4, int(math.ceil(4 * z * z * max(p * (1 - p), 0.25 / 16) / width**2 + 4 * z * z / width)))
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
    level = check_level(level)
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
    level = check_level(level)
    if interval_method(method) == "wilson":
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
    if m0 > 2.0**52:  # beyond float resolution of the counts: the closed form itself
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
    k_, n_ = (float(v) for v in check_counts(k, n))
    p = k_ / n_ if n_ > 0 else math.nan
    lo, hi = (float(v) for v in one_sided_bounds(k, n, level, method))
    sym = ">=" if direction == "at_least" else "<="
    claim = f"rate {sym} {target:g}"
    verdict = _claim_verdict(lo, hi, target, direction)
    need = 0
    if verdict == "too few realizations":
        need = _n_to_settle(p, int(n), target, direction, level, method) if n > 0 and p != target else -1
    msg = (
        f"{claim}: {verdict} (estimate {p:.4g}, one-sided {level:.0%} bounds [{lo:.4g}, {hi:.4g}], n={n}"
        + (f"; about {need} realizations needed)" if need > 0 else ")")
    )
    return ClaimCheck(claim, verdict, p, lo, hi, int(n), int(need), msg)
