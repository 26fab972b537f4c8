"""Statistics against closed forms and independent computations."""

import math

import numpy as np
import pytest
from scipy import stats as st

from lpvjax.evaluate import stats
from lpvjax.errors import ConfigError


def _wilson_by_hand(k, n, z):
    # Wilson (1927): roots of (p - k/n)^2 = z^2 p (1 - p) / n, solved as a quadratic in p
    ph = k / n
    a = 1 + z * z / n
    b = -(2 * ph + z * z / n)
    c = ph * ph
    disc = math.sqrt(b * b - 4 * a * c)
    return (-b - disc) / (2 * a), (-b + disc) / (2 * a)


@pytest.mark.parametrize("k,n,level", [(0, 10, 0.95), (3, 10, 0.95), (10, 10, 0.9), (47, 100, 0.99), (1, 1000, 0.95)])
def test_wilson_matches_quadratic_roots(k, n, level):
    z = st.norm.ppf(0.5 + level / 2)
    lo, hi = stats.wilson_interval(k, n, level)
    elo, ehi = _wilson_by_hand(k, n, z)
    assert lo == pytest.approx(max(elo, 0.0), abs=1e-12)
    assert hi == pytest.approx(min(ehi, 1.0), abs=1e-12)


def test_wilson_vectorised_and_empty():
    lo, hi = stats.wilson_interval([0, 5], [0, 10])
    assert (lo[0], hi[0]) == (0.0, 1.0)
    z = st.norm.ppf(0.975)
    assert lo[1] == pytest.approx(_wilson_by_hand(5, 10, z)[0], abs=1e-12)


@pytest.mark.parametrize("k,n,level", [(0, 20, 0.95), (1, 20, 0.95), (7, 20, 0.9), (20, 20, 0.95), (250, 1000, 0.99)])
def test_clopper_pearson_vs_beta_quantiles(k, n, level):
    a = 1 - level
    lo, hi = stats.clopper_pearson_interval(k, n, level)
    elo = 0.0 if k == 0 else st.beta.ppf(a / 2, k, n - k + 1)
    ehi = 1.0 if k == n else st.beta.ppf(1 - a / 2, k + 1, n - k)
    assert lo == pytest.approx(elo, abs=1e-12)
    assert hi == pytest.approx(ehi, abs=1e-12)
    # defining property: binomial tail at the bounds equals a/2
    if k > 0:
        assert st.binom.sf(k - 1, n, lo) == pytest.approx(a / 2, rel=1e-8)
    if k < n:
        assert st.binom.cdf(k, n, hi) == pytest.approx(a / 2, rel=1e-8)


def test_clopper_pearson_zero_closed_form():
    # k = 0: upper bound 1 - (a/2)^(1/n)
    lo, hi = stats.clopper_pearson_interval(0, 50, 0.95)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 50), rel=1e-10)


def test_proportion_interval_methods_and_errors():
    p, lo, hi = stats.proportion_interval(3, 12, method="clopper-pearson")
    assert p == pytest.approx(0.25) and lo < 0.25 < hi
    with pytest.raises(ConfigError, match="method"):
        stats.proportion_interval(1, 2, method="wald")
    with pytest.raises(ConfigError, match="level"):
        stats.wilson_interval(1, 2, level=1.0)
    with pytest.raises(ConfigError, match="k <= n"):
        stats.wilson_interval(3, 2)


def test_poisson_rate_interval_zero_events():
    # 0 events: upper bound -ln(a/2) / T (chi2 with 2 dof is exponential)
    rate, lo, hi = stats.poisson_rate_interval(0, 2.0, 0.95)
    assert rate == 0 and lo == 0 and hi == pytest.approx(-math.log(0.025) / 2.0, rel=1e-10)
    # c events: Poisson tails at the bounds equal a/2
    rate, lo, hi = stats.poisson_rate_interval(4, 1.0, 0.9)
    assert st.poisson.sf(3, lo) == pytest.approx(0.05, rel=1e-8)
    assert st.poisson.cdf(4, hi) == pytest.approx(0.05, rel=1e-8)


def test_bootstrap_mean_matches_normal_theory():
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 2.0, size=400)
    est, lo, hi = stats.bootstrap_ci(x, "mean", n_boot=4000, seed=2)
    half = 1.96 * x.std(ddof=0) / math.sqrt(x.size)
    assert est == pytest.approx(x.mean())
    assert lo == pytest.approx(x.mean() - half, abs=0.25 * half)
    assert hi == pytest.approx(x.mean() + half, abs=0.25 * half)


def test_bootstrap_bca_agrees_with_scipy():
    rng = np.random.default_rng(5)
    x = rng.exponential(1.0, size=150)  # skewed: BCa differs from percentile
    est, lo, hi = stats.bootstrap_ci(x, "mean", n_boot=6000, seed=3, method="bca")
    ref = st.bootstrap((x,), np.mean, n_resamples=6000, method="BCa", random_state=4).confidence_interval
    width = ref.high - ref.low
    assert lo == pytest.approx(ref.low, abs=0.06 * width)
    assert hi == pytest.approx(ref.high, abs=0.06 * width)
    _, plo, phi = stats.bootstrap_ci(x, "mean", n_boot=6000, seed=3)
    assert lo > plo  # right-skew shifts the BCa interval up


def test_bootstrap_seeded_and_degenerate():
    x = np.arange(20.0)
    assert stats.bootstrap_ci(x, "median", seed=7) == stats.bootstrap_ci(x, "median", seed=7)
    assert stats.bootstrap_ci([np.nan, np.nan]) == pytest.approx((np.nan,) * 3, nan_ok=True)
    assert stats.bootstrap_ci([2.0, 2.0, np.nan]) == (2.0, 2.0, 2.0)


def test_mcnemar_exact_hand_computed():
    # b = 1, c = 8: two-sided exact p = 2 * sum_{i<=1} C(9,i)/2^9 = 2*10/512
    a = np.array([1] * 5 + [1] * 1 + [0] * 8 + [0] * 6, bool)
    b = np.array([1] * 5 + [0] * 1 + [1] * 8 + [0] * 6, bool)
    r = stats.mcnemar(a, b)
    assert (r.b, r.c, r.method) == (1, 8, "exact")
    assert r.pvalue == pytest.approx(20 / 512, rel=1e-12)


def test_mcnemar_chi2_continuity_hand_computed():
    # b = 30, c = 12: chi2 = (|30-12|-1)^2 / 42 = 289/42; p = erfc(sqrt(chi2/2))
    r = stats.mcnemar_counts(30, 12)
    chi = 289 / 42
    assert r.method == "chi2-cc" and r.statistic == pytest.approx(chi)
    assert r.pvalue == pytest.approx(math.erfc(math.sqrt(chi / 2)), rel=1e-10)
    assert stats.mcnemar_counts(0, 0).pvalue == 1.0
    with pytest.raises(ConfigError, match="length"):
        stats.mcnemar([True], [True, False])


def test_mann_whitney_small_exact():
    # x entirely above y (3 vs 3): U = 9, exact two-sided p = 2/C(6,3) = 0.1
    u, p = stats.mann_whitney([4, 5, 6, np.nan], [1, 2, 3])
    assert u == 9 and p == pytest.approx(0.1, rel=1e-12)


def test_paired_bootstrap_detects_shift_and_null():
    rng = np.random.default_rng(0)
    base = rng.exponential(1.0, 200)
    shifted = base + 0.3 + rng.normal(0, 0.05, 200)
    r = stats.paired_bootstrap(shifted, base, "median", seed=1)
    assert r["n_pairs"] == 200 and r["lo"] > 0.25 and r["hi"] < 0.35 and r["pvalue"] < 0.01
    same = stats.paired_bootstrap(base + rng.normal(0, 0.05, 200), base, "median", seed=1)
    assert same["lo"] < 0 < same["hi"] and same["pvalue"] > 0.05


def test_n_for_width_is_minimal():
    for p, w, method in [(0.5, 0.1, "wilson"), (0.95, 0.05, "wilson"), (0.01, 0.02, "clopper-pearson")]:
        n = stats.n_for_width(w, p, 0.95, method)
        _, lo, hi = stats.proportion_interval(p * n, n, 0.95, method)
        _, lo1, hi1 = stats.proportion_interval(p * (n - 1), n - 1, 0.95, method)
        assert hi - lo <= w < hi1 - lo1
    # Wald closed form is close for p = 0.5 (z^2 / w^2 = 384.1 for w = 0.1)
    assert abs(stats.n_for_width(0.1) - 1.959964 ** 2 / 0.1 ** 2) < 5
    with pytest.raises(ConfigError, match="width"):
        stats.n_for_width(0.0)


def test_n_for_zero_events_rule_of_three():
    n = stats.n_for_zero_events(0.01, 0.95)
    assert 0.99 ** n <= 0.05 < 0.99 ** (n - 1)
    assert abs(n - 300) < 2


def test_assess_claim_verdicts():
    assert stats.assess_claim(100, 100, 0.95).verdict == "supported"
    assert stats.assess_claim(50, 100, 0.95).verdict == "refuted"
    c = stats.assess_claim(19, 20, 0.9)
    assert c.verdict == "too few realizations" and c.n_needed > 20
    # the suggested n really settles it at the observed rate
    _, lo, _ = stats.proportion_interval(0.95 * c.n_needed, c.n_needed)
    assert lo >= 0.9
    assert stats.assess_claim(0, 400, 0.01, "at_most").verdict == "supported"
