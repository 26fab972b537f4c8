"""Statistics against closed forms and independent computations."""

import math

import numpy as np
import pytest
from scipy import stats as st

from lpvjax.errors import ConfigError
from lpvjax.evaluate import stats
from lpvjax.evaluate.stats.resampling import as_statistic


def _wilson_by_hand(k, n, z):
    # Wilson (1927): roots of (p - k/n)^2 = z^2 p (1 - p) / n, solved as a quadratic in p
    ph = k / n
    a = 1 + z * z / n
    b = -(2 * ph + z * z / n)
    c = ph * ph
    disc = math.sqrt(b * b - 4 * a * c)
    return (-b - disc) / (2 * a), (-b + disc) / (2 * a)


@pytest.mark.parametrize(
    "k,n,level", [(0, 10, 0.95), (3, 10, 0.95), (10, 10, 0.9), (47, 100, 0.99), (1, 1000, 0.95)]
)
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


@pytest.mark.parametrize(
    "k,n,level", [(0, 20, 0.95), (1, 20, 0.95), (7, 20, 0.9), (20, 20, 0.95), (250, 1000, 0.99)]
)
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
    # no spread, no interval: one value or all equal keeps the estimate, NaN bounds (not a zero-width "certainty")
    for x in ([2.0, 2.0, np.nan], [3.0], [5.0] * 50, [1.0, 1.0 + 1e-15]):
        for method in ("percentile", "bca"):
            est, lo, hi = stats.bootstrap_ci(x, "median", method=method)
            assert est == pytest.approx(x[0]) and math.isnan(lo) and math.isnan(hi)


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
    assert abs(stats.n_for_width(0.1) - 1.959964**2 / 0.1**2) < 5
    with pytest.raises(ConfigError, match="width"):
        stats.n_for_width(0.0)


def test_n_for_zero_events_rule_of_three():
    n = stats.n_for_zero_events(0.01, 0.95)
    assert 0.99**n <= 0.05 < 0.99 ** (n - 1)
    assert abs(n - 300) < 2


def test_assess_claim_verdicts():
    assert stats.assess_claim(100, 100, 0.95).verdict == "supported"
    assert stats.assess_claim(50, 100, 0.95).verdict == "refuted"
    c = stats.assess_claim(19, 20, 0.9)
    assert c.verdict == "too few realizations" and c.n_needed > 20
    # the suggested n is the smallest that settles it at the observed rate (one-sided 95 % = two-sided 90 %)
    _, lo, _ = stats.proportion_interval(0.95 * c.n_needed, c.n_needed, 0.90)
    _, lo1, _ = stats.proportion_interval(0.95 * (c.n_needed - 1), c.n_needed - 1, 0.90)
    assert lo >= 0.9 > lo1
    assert stats.assess_claim(0, 400, 0.01, "at_most").verdict == "supported"


# ------------------------------------------------------------------ invalid input


@pytest.mark.parametrize(
    "count,exposure,match",
    [
        (-1, 10.0, "count"),
        (np.nan, 1.0, "count"),
        (2.5, 1.0, "count"),
        (np.inf, 1.0, "count"),
        (3, -2.0, "exposure"),
        (1, 0.0, "exposure"),
        (1, np.nan, "exposure"),
        ([1, 2], [1.0, -1.0], "exposure"),
    ],
)
def test_poisson_rate_interval_rejects_invalid(count, exposure, match):
    # a negative count or a non-positive exposure is an error (no negative rate, infinity, inverted interval)
    with pytest.raises(ConfigError, match=match):
        stats.poisson_rate_interval(count, exposure)


def test_poisson_zero_exposure_zero_events_is_uninformative():
    rate, lo, hi = stats.poisson_rate_interval([0, 2], [0.0, 4.0])
    assert math.isnan(rate[0]) and lo[0] == 0 and hi[0] == math.inf
    assert rate[1] == 0.5 and st.poisson.cdf(2, hi[1] * 4.0) == pytest.approx(0.025, rel=1e-8)


@pytest.mark.parametrize(
    "fn", [stats.wilson_interval, stats.clopper_pearson_interval, stats.proportion_interval]
)
def test_proportion_intervals_reject_nan(fn):
    # a NaN count or size is an error, not the interval (0, 1)
    for k, n in ((1, np.nan), (np.nan, 10), ([1, 2], [10, np.inf])):
        with pytest.raises(ConfigError, match="finite"):
            fn(k, n)
    assert stats.wilson_interval(0, 0) == (0.0, 1.0)  # n = 0 stays the documented uninformative interval


def test_mcnemar_rejects_non_counts_and_nan_outcomes():
    # counts are non-negative integers (2.7 is not truncated to 2); NaN outcomes are an error, not True
    for b, c in ((2.7, 3), (np.nan, 1), (1, -1), ("x", 1)):
        with pytest.raises(ConfigError, match="mcnemar"):
            stats.mcnemar_counts(b, c)
    assert stats.mcnemar_counts(np.int64(3), 1.0).b == 3
    with pytest.raises(ConfigError, match="outcomes a"):
        stats.mcnemar([np.nan, 1.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="outcomes b"):
        stats.mcnemar([True, False], [1, 2])
    with pytest.raises(ConfigError, match="outcomes a"):
        stats.mcnemar(np.array([True, None], dtype=object), [True, False])
    assert stats.mcnemar([1, 0, 1], [0, 0, 1]).b == 1


# ------------------------------------------------------------------ bootstrap


@pytest.mark.parametrize("n_boot", [0, 1, 99, 2.5, True])
def test_bootstrap_needs_enough_resamples(n_boot):
    # too few resamples are an error: no IndexError, no interval that excludes the estimate
    with pytest.raises(ConfigError, match="n_boot"):
        stats.bootstrap_ci(np.arange(10.0), "mean", n_boot=n_boot)
    with pytest.raises(ConfigError, match="n_boot"):
        stats.paired_bootstrap(np.arange(10.0), np.zeros(10), n_boot=n_boot)


@pytest.mark.parametrize("stat", ["mean", "median", "p90", np.median])
@pytest.mark.parametrize("n", [2, 3, 4, 7, 50])
def test_fast_jackknife_matches_leave_one_out(stat, n):
    x = np.random.default_rng(n).exponential(size=n)
    f = as_statistic(stat)
    brute = np.sort([f(np.delete(x, i), axis=-1) for i in range(n)])
    np.testing.assert_allclose(np.sort(stats.jackknife(x, stat)), brute, rtol=1e-12, atol=1e-12)


def test_generic_jackknife_exact_then_grouped():
    x = np.random.default_rng(0).normal(size=40)
    sd = lambda a, axis=-1: np.std(a, axis=axis)  # noqa: E731
    np.testing.assert_allclose(
        stats.jackknife(x, sd), [np.std(np.delete(x, i)) for i in range(40)], rtol=1e-12
    )
    g = stats.jackknife(x, sd, max_groups=8)  # delete-5 jackknife: group g holds indices g, g + 8, ...
    assert g.shape == (8,)
    assert g[3] == pytest.approx(np.std(np.delete(x, np.arange(3, 40, 8))), rel=1e-12)


def test_bca_acceleration_grouped_agrees_and_is_fast():
    import time

    x = np.random.default_rng(3).exponential(size=8000)
    sd = lambda a, axis=-1: np.std(a, axis=axis)  # noqa: E731

    # the acceleration a = sum d^3 / (6 (sum d^2)^1.5) from 1000 groups estimates the same quantity as from 8000
    def acc(j):
        d = j.mean() - j
        return np.sum(d**3) / (6 * np.sum(d * d) ** 1.5)

    loo = stats.jackknife(x, sd, max_groups=8000)
    assert acc(stats.jackknife(x, sd)) == pytest.approx(acc(loo), rel=0.15)
    # the BCa jackknife is O(n): 10^6 values in well under 2 s (an O(n^2) one would take about an hour)
    y = np.random.default_rng(4).exponential(size=10**6)
    t = time.perf_counter()
    for s in ("mean", "median", "p90"):
        stats.jackknife(y, s)
    assert time.perf_counter() - t < 2.0


def test_bca_ties_up_to_rounding_scale_equivariant():
    # lattice data: many resampled means equal the estimate mathematically; in units of 0.01 they differ by
    # rounding, and exact float equality miscounted the ties (lower bound 1.2478 instead of 1.25)
    k = np.random.default_rng(0).integers(0, 4, 40).astype(float)
    a = stats.bootstrap_ci(k, "mean", n_boot=2000, seed=1, method="bca")
    b = stats.bootstrap_ci(k * 0.01, "mean", n_boot=2000, seed=1, method="bca")
    np.testing.assert_allclose(np.array(b) * 100, a, rtol=1e-9)


# ------------------------------------------------------------------ paired comparison


def test_paired_bootstrap_one_pair_is_no_evidence():
    # one pair is no evidence (p is not 0), and the level is checked on that path too
    r = stats.paired_bootstrap([2.0], [1.5])
    assert r["n_pairs"] == 1 and r["estimate"] == 0.5
    assert math.isnan(r["pvalue"]) and math.isnan(r["lo"]) and math.isnan(r["hi"])
    with pytest.raises(ConfigError, match="level"):
        stats.paired_bootstrap([2.0], [1.5], level=2.0)
    e = stats.paired_bootstrap([np.nan], [1.0])
    assert e["n_pairs"] == 0 and math.isnan(e["estimate"]) and math.isnan(e["pvalue"])


def test_sign_flip_exact_hand_computed():
    # all 4 differences positive and distinct: the mean's |T| is matched only by all-+ and all-- (2/16)
    assert stats.sign_flip_test([1.0, 2.0, 3.0, 4.5], "mean") == pytest.approx(2 / 16)
    # d = (1, 2, -3) has mean 0: every sign pattern is at least as extreme
    assert stats.sign_flip_test([1.0, 2.0, -3.0], "mean") == 1.0
    assert stats.sign_flip_test([0.0, 0.0, 0.0], "median") == 1.0
    assert math.isnan(stats.sign_flip_test([1.0], "mean"))
    # the paired comparison reports the same p-value
    x, y = np.array([3.0, 5.0, 2.5, 7.0]), np.array([2.0, 3.0, 1.5, 2.5])
    assert stats.paired_bootstrap(x, y, "mean")["pvalue"] == pytest.approx(2 / 16)


@pytest.mark.slow
@pytest.mark.parametrize("stat", ["median", "mean"])
def test_sign_flip_type_one_error_under_true_null(stat):
    # pairs (x, y) iid: H0 true. Before (bootstrap mass on either side of 0, median): type-I error 0.2455 at
    # n = 3, 0.0835 at n = 8, 0.0590 at n = 30 (R = 2000). The exact / Monte Carlo sign-flip test is valid:
    # its rejection rate at 0.05 is <= 0.05 up to Monte Carlo error (3 SE of R = 2000 draws: 0.015).
    # Measured: median 0, 0, 0.0495; mean 0, 0.047, 0.055 at n = 3, 8, 30.
    R, alpha = 2000, 0.05
    se = math.sqrt(alpha * (1 - alpha) / R)
    rates = {}
    for n in (3, 8, 30):
        rng = np.random.default_rng(100 + n)
        rej = 0
        for r in range(R):
            d = rng.exponential(1.0, n) - rng.exponential(1.0, n)
            rej += stats.sign_flip_test(d, stat, n_perm=499, seed=r) <= alpha
        rates[n] = rej / R
        assert rates[n] <= alpha + 3 * se, (n, rates)
    assert rates[3] == 0.0  # 3 pairs: the smallest attainable p-value is 2/8 (mean) or 4/8 (median)
    if stat == "mean":  # not vacuous: the exact test at n = 8 has size 12/256 = 0.047 for continuous data
        assert rates[8] > alpha - 4 * se and rates[30] > alpha - 4 * se


def test_sign_flip_monte_carlo_memory_is_bounded(monkeypatch):
    # resampling runs in blocks of at most _BLOCK values (one (n_boot, n) array would be 14.9 GiB at n = 10^6)
    from lpvjax.evaluate.stats import resampling

    monkeypatch.setattr(
        resampling, "_BLOCK", 1000
    )  # where the blocks are sized (stats gathers the functions)
    biggest = []
    orig = as_statistic("median")

    def spy(a, axis=-1):
        biggest.append(a.size)
        return orig(a, axis=axis)

    d = np.random.default_rng(0).normal(0.3, 1.0, 200)
    r = stats.paired_bootstrap(d, np.zeros(200), spy, n_boot=300)
    assert max(biggest) <= 1000 and r["pvalue"] < 0.05 and r["lo"] < 0.3 < r["hi"]


# ------------------------------------------------------------------ claims


def test_assess_claim_n_needed_without_cap():
    # the search has no cap (a cap at 10^7 would report 11641594); the one-sided Wilson boundary is
    # n = z^2 t (1 - t) / (p - t)^2 = 6.76e13 with z = 1.645
    c = stats.assess_claim(500000, 10**6, 0.5000001)
    z = st.norm.ppf(0.95)
    exact = z * z * 0.5000001 * 0.4999999 / 1e-7**2
    assert c.verdict == "too few realizations" and c.n_needed == pytest.approx(exact, rel=1e-6)
    # Clopper-Pearson, at least as wide: the search (no cap) finds the smallest settling n
    cp = stats.assess_claim(90, 100, 0.93, method="clopper-pearson")
    m = cp.n_needed
    assert (
        stats.one_sided_bounds(0.9 * m, m, method="cp")[1]
        < 0.93
        <= stats.one_sided_bounds(0.9 * (m - 1), m - 1, method="cp")[1]
    )


@pytest.mark.parametrize("rate", [0.05, 0.01, 0.2])
@pytest.mark.parametrize("method", ["clopper-pearson", "wilson"])
def test_zero_event_planning_agrees_with_claims(rate, method):
    # the zero-event plan and the claim agree (both one-sided): n_for_zero_events(0.05) = 59 supports 0 of 59
    n = stats.n_for_zero_events(rate, 0.95, method)
    assert stats.assess_claim(0, n, rate, "at_most", 0.95, method).verdict == "supported"
    assert stats.assess_claim(0, n - 1, rate, "at_most", 0.95, method).verdict == "too few realizations"
    assert stats.assess_claim(0, n - 1, rate, "at_most", 0.95, method).n_needed == n
    assert stats.n_for_zero_events(0.05) == 59


@pytest.mark.parametrize("rate", [0.05, 0.01, 0.2, 0.001])
def test_clopper_pearson_zero_event_size_is_the_closed_form(rate):
    # with no event in n flights the one-sided Clopper-Pearson bound is 1 - (1 - level)^(1/n): the smallest n
    # whose bound is at most the rate
    n = stats.n_for_zero_events(rate, 0.95, "clopper-pearson")
    assert 1 - 0.05 ** (1 / n) <= rate < 1 - 0.05 ** (1 / (n - 1))


def test_one_sided_bounds_are_one_sided():
    lo, hi = stats.one_sided_bounds(3, 20, 0.95, "clopper-pearson")
    assert st.binom.sf(2, 20, lo) == pytest.approx(0.05, rel=1e-8)  # each tail at 1 - level
    assert st.binom.cdf(3, 20, hi) == pytest.approx(0.05, rel=1e-8)
    with pytest.raises(ConfigError, match="one-sided"):
        stats.one_sided_bounds(3, 20, 0.4)
