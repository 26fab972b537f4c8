"""Decisions on constructed signatures and alarm arrays; tuning on synthetic peaks."""

import math

import numpy as np
import pandas as pd
import pytest
from fakesim import as_result
from scipy import stats as st

import lpvjax.evaluate as dec
from lpvjax.errors import ConfigError

INF = np.inf
GOS = 1 - np.eye(4, dtype=int)  # Table 2: residual k ignores sensor k


def test_match_signature_table2():
    # the paper's example: S = [1 1 0 1] isolates sensor 3 (index 2)
    assert dec.match_signature([1, 1, 0, 1], GOS) == 2
    for k in range(4):
        assert dec.match_signature(GOS[:, k], GOS) == k
    assert dec.match_signature([0, 0, 0, 0], GOS) == dec.NONE
    assert dec.match_signature([1, 1, 1, 1], GOS) == dec.UNKNOWN
    assert dec.match_signature([1, 1, 0, 0], GOS) == dec.UNKNOWN


def test_match_signature_ambiguous_columns_never_guess():
    inc = np.array([[1, 1, 0], [1, 1, 1], [0, 0, 1]])  # sensors 0 and 1 share a column
    assert dec.match_signature([1, 1, 0], inc) == dec.UNKNOWN
    assert dec.match_signature([0, 1, 1], inc) == 2
    with pytest.raises(ConfigError, match="incidence"):
        dec.match_signature([1, 1, 0, 1], inc)


def test_isolate_window():
    first = np.array([[1.0, 1.5, INF, 3.9], [INF] * 4, [5.0, 5.0, 5.0, 5.0]])
    iso, sig = dec.isolate(first, GOS, window=3.0)
    assert iso.tolist() == [2, dec.NONE, dec.UNKNOWN]
    assert sig[0].tolist() == [True, True, False, True]
    iso2, _ = dec.isolate(first, GOS, window=2.0)  # r3 alarms too late to count
    assert iso2[0] == dec.UNKNOWN
    with pytest.raises(ConfigError, match="window"):
        dec.isolate(first, GOS, window=-1.0)


def _fake(rows, pre, post, end=INF):
    """A SimResult-like object: rows of (fault_sensor, onset, status); alarms (N, p, J)."""
    n = len(rows)
    table = pd.DataFrame(
        {
            "realization": np.arange(n),
            "fault_sensor": [r[0] for r in rows],
            "fault_type": ["bias" if r[0] >= 0 else "none" for r in rows],
            "magnitude": [1.0 if r[0] >= 0 else 0.0 for r in rows],
            "onset": [r[1] for r in rows],
            "end": end,
            "status": [r[2] for r in rows],
        }
    )
    pre, post = np.asarray(pre, float), np.asarray(post, float)
    p = pre.shape[1]
    for k in range(p):
        table[f"r{k}_ppeak_pre"] = 0.0
        table[f"r{k}_ppeak_post"] = 0.0
    alarms = {
        "thresholds": np.ones((p, pre.shape[2])),
        "first_alarm_pre": pre,
        "first_alarm_post": post,
        "alarm_time_pre": np.zeros_like(pre),
    }
    res = as_result(table, alarms=alarms)
    res.meta.update({"incidence": GOS, "eval_start": 2.0})
    return res


def test_decide_constructed():
    # 4 realizations, p = 4, J = 2 threshold columns (column 1 = higher threshold: fewer alarms)
    pre = np.full((4, 4, 2), INF)
    post = np.full((4, 4, 2), INF)
    pre[1, 3, 0] = 4.0  # false alarm at column 0 only
    post[0, :, 0] = [10.2, 10.5, INF, 11.0]  # sensor-2 fault, isolated
    post[0, :, 1] = [10.8, INF, INF, INF]  # higher threshold: unknown
    post[1, :, 0] = [20.0, INF, 20.1, 20.3]  # sensor-1 fault after a false alarm: pre-alarmed
    post[1, :, 1] = [20.0, INF, 20.1, 20.3]  # ... but not at column 1 (no pre alarm there)
    post[2, :, 0] = [7.0, 7.0, 7.0, 7.0]  # diverged: ignored
    post[3, :, 0] = [9.0, 9.0, 9.0, 9.0]  # fault-free: the post window is empty
    rows = [(2, 10.0, "ok"), (1, 15.0, "ok"), (0, 5.0, "diverged"), (-1, INF, "ok")]
    r = _fake(rows, pre, post)
    d = dec.decide(r, 0, window=1.0)
    assert d["false_alarm"].tolist() == [False, True, False, False]
    assert d["pre_alarmed"].tolist() == [False, True, False, False]
    assert d["detected"].tolist() == [True, False, False, False]
    assert d["detection_time"].iloc[0] == pytest.approx(10.2)
    assert math.isnan(d["detection_time"].iloc[1]) and math.isnan(d["detection_time"].iloc[3])
    assert d["isolated"].tolist() == [2, dec.PRE_ALARMED, dec.NONE, dec.NONE]
    assert d["signature"].iloc[0] == "1101"
    d1 = dec.decide(r, 1, window=1.0)
    assert d1["isolated"].iloc[0] == dec.UNKNOWN and not d1["false_alarm"].iloc[1]
    assert d1["detected"].iloc[1] and d1["detection_delay"].iloc[1] == pytest.approx(5.0)
    assert d1["isolated"].iloc[1] == 1
    assert "false_alarm" not in r.table.columns  # input untouched
    with pytest.raises(ConfigError, match="threshold_column"):
        dec.decide(r, 5)
    r.meta = {}
    with pytest.raises(ConfigError, match="incidence"):
        dec.decide(r, 0)


def test_alarm_still_active_at_onset_is_no_detection():
    # a false alarm raised at 15 s and still active at the 20 s onset reads first_post == onset exactly
    pre = np.full((2, 4, 1), INF)
    post = np.full((2, 4, 1), INF)
    pre[0, 3, 0] = 15.0
    post[0, 3, 0] = 20.0
    post[1, 0, 0] = 20.0  # no pre-onset alarm: an alarm at the onset sample is a new one (a step fault)
    post[1, 2, 0] = post[1, 3, 0] = 20.5
    r = _fake([(1, 20.0, "ok"), (1, 20.0, "ok")], pre, post)
    d = dec.decide(r, 0, window=1.0)
    assert d["pre_alarmed"].tolist() == [True, False] and d["false_alarm"].tolist() == [True, False]
    assert d["detected"].tolist() == [False, True]  # was: detected with delay 0, then isolated
    assert d["detection_delay"].iloc[1] == 0.0
    assert d["isolated"].tolist() == [dec.PRE_ALARMED, 1]
    assert dec.decision_label(dec.PRE_ALARMED) == "pre-alarmed"


def test_alarms_after_the_fault_ends_are_no_detection():
    pre = np.full((2, 4, 1), INF)
    post = np.full((2, 4, 1), INF)
    post[0, 1:, 0] = 27.0  # fault on sensor 0 over [20, 25): every alarm comes after its end
    post[1, 1:, 0] = 22.0
    r = _fake([(0, 20.0, "ok"), (0, 20.0, "ok")], pre, post, end=25.0)
    d = dec.decide(r, 0)
    assert d["detected"].tolist() == [False, True]
    assert d["isolated"].tolist() == [dec.NONE, 0]
    late = dec.decide(r, 0, after_end=3.0)  # a configured window after the end counts
    assert late["detected"].tolist() == [True, True] and late["isolated"].iloc[0] == 0
    with pytest.raises(ConfigError, match="after_end"):
        dec.decide(r, 0, after_end=-1.0)


def test_alarm_outside_the_incidence_column_is_no_detection():
    # a fault on sensor 0: Table 2 says r0 (the member without sensor 0) does not respond to it
    pre = np.full((2, 4, 1), INF)
    post = np.full((2, 4, 1), INF)
    post[0, 0, 0] = 21.0  # only r0 alarms
    post[1, 0, 0], post[1, 2, 0] = 21.0, 23.5  # r0 first, then a responding residual
    r = _fake([(0, 20.0, "ok"), (0, 20.0, "ok")], pre, post)
    d = dec.decide(r, 0, window=1.0)
    assert d["detected"].tolist() == [False, True] and d["other_alarm"].tolist() == [True, False]
    assert d["alarmed"].tolist() == [True, True]
    assert d["detection_time"].iloc[1] == pytest.approx(23.5)  # the first alarm of a responding residual
    assert d["isolated"].tolist() == [dec.UNKNOWN, dec.UNKNOWN]  # the isolator sees every residual
    assert d["signature"].tolist() == ["1000", "1000"]


def _peaks(n, p, rng, corr=0.0):
    """Synthetic fault-free peaks: Gaussian copula with common correlation, exponential margins."""
    z = math.sqrt(corr) * rng.normal(size=(n, 1)) + math.sqrt(1 - corr) * rng.normal(size=(n, p))
    v = -np.log(st.norm.sf(z))
    t = pd.DataFrame({f"r{k}_ppeak_pre": v[:, k] for k in range(p)})
    t["fault_sensor"], t["status"] = -1, "ok"
    for k in range(p):
        t[f"r{k}_ppeak_post"] = np.nan
    return as_result(t)


def test_tune_sidak_thresholds_are_order_statistics():
    rng = np.random.default_rng(0)
    t = _peaks(4000, 4, rng)
    res = dec.tune_thresholds(t, far=0.05, correction="sidak")
    a = 1 - 0.95**0.25
    m = math.floor(a * 4001)
    assert res.alpha_per_residual == pytest.approx(a)
    for k in range(4):
        v = t.peaks.ppeak_pre[:, k]
        assert np.sum(v > res.thresholds[k]) == m - 1  # m-th largest
        # exponential margins: the (1 - a) quantile is -ln(a)
        assert res.thresholds[k] == pytest.approx(-math.log(a), rel=0.12)


@pytest.mark.parametrize("correction,corr", [("sidak", 0.0), ("joint", 0.6)])
def test_tuned_far_holds_on_held_out(correction, corr):
    rng = np.random.default_rng(1)
    res = dec.tune_thresholds(_peaks(6000, 4, rng, corr), far=0.02, correction=correction)
    val = dec.validate_far(_peaks(6000, 4, np.random.default_rng(2), corr), res.thresholds, 0.02)
    assert val["contains_target"], val
    assert val["n"] == 6000


def test_sidak_conservative_under_correlation():
    rng = np.random.default_rng(3)
    res = dec.tune_thresholds(_peaks(6000, 4, rng, 0.8), far=0.05, correction="bonferroni")
    val = dec.validate_far(_peaks(6000, 4, np.random.default_rng(4), 0.8), res.thresholds, 0.05)
    assert val["hi"] < 0.05  # strongly correlated residuals: Bonferroni well below target


def test_tune_errors():
    t = _peaks(300, 4, np.random.default_rng(0))
    need = dec.required_runs(0.01, 4, "sidak")
    a = 1 - 0.99**0.25
    assert math.floor(a * (need + 1)) >= 5 > math.floor(a * need)  # the smallest n with rank m >= 5
    with pytest.raises(ConfigError, match=rf"need at least {need}"):
        dec.tune_thresholds(t, far=0.01)
    for bad in (0.0, 1.0, -0.1, "x"):
        with pytest.raises(ConfigError, match="far"):
            dec.tune_thresholds(t, far=bad)
    with pytest.raises(ConfigError, match="correction"):
        dec.tune_thresholds(t, far=0.2, correction="holm")
    with pytest.raises(ConfigError, match="thresholds"):
        dec.validate_far(t, [1.0, 2.0], 0.1)


def _exp_peaks(n, p, seed):
    return np.random.default_rng(seed).exponential(size=(n, p))


def _true_far(thr):
    # independent Exp(1) peaks: P(any residual above its threshold) in closed form
    return 1.0 - np.prod(1.0 - np.exp(-np.asarray(thr)))


@pytest.mark.parametrize("p", [4, 6, 8])
@pytest.mark.parametrize("correction", ["sidak", "bonferroni", "joint"])
@pytest.mark.parametrize("confidence", [None, 0.95])
def test_required_runs_guarantees_every_rank(p, correction, confidence):
    # every rank is at least 1: with "joint" and ceil(5 / FAR) = 100 runs, p >= 6 would give the Šidák rank
    # floor(a (n + 1)) = 0 and thresholds built on the column *minima*
    need = dec.required_runs(0.05, p, correction, confidence=confidence)
    v = _exp_peaks(need, p, 1)
    r = dec.thresholds_from_peaks(v, 0.05, correction, confidence=confidence)
    norm = r.thresholds / r.info.get("joint_scale", 1.0)
    n1 = r.info.get("split", {}).get("normalization_runs", need)
    # the per-residual step rests on >= 5 peaks; for "joint" it only normalizes (rank >= 1, never the minimum)
    assert np.all(np.sum(v[:n1] >= norm, axis=0) >= (1 if correction == "joint" else 5))
    assert np.all(norm > v[:n1].min(axis=0))
    assert r.exceedances >= 5
    with pytest.raises(ConfigError, match=rf"need at least {need}\b"):
        dec.thresholds_from_peaks(v[:-1], 0.05, correction, confidence=confidence)


def test_joint_many_residuals_never_uses_column_minima():
    # n = 100 would give the Šidák rank floor(0.0085 * 101) = 0 (column minima); the required n gives rank 1
    need = dec.required_runs(0.05, 6, "joint")
    assert need == 117 and math.floor(dec.per_residual_alpha(0.05, 6) * (need + 1)) == 1
    with pytest.raises(ConfigError, match="need at least 117"):
        dec.thresholds_from_peaks(_exp_peaks(100, 6, 0), 0.05, "joint")
    v = _exp_peaks(587, 6, 0)
    r = dec.thresholds_from_peaks(v, 0.05, "joint")
    m = math.floor(dec.per_residual_alpha(0.05, 6) * 588)
    np.testing.assert_allclose(r.thresholds / r.info["joint_scale"], np.sort(v, axis=0)[-m], rtol=1e-12)
    assert m == 5 and np.all(r.thresholds > np.quantile(v, 0.9, axis=0))
    with pytest.raises(ConfigError, match="min_exceed"):
        dec.thresholds_from_peaks(v, 0.05, "joint", min_exceed=0)


@pytest.mark.parametrize(
    "bad,match", [(np.nan, r"residual r1: 1 of 400 .* NaN"), (np.inf, r"residual r1: 1 of 400 .* infinite")]
)
def test_tune_rejects_nonfinite_peaks(bad, match):
    # a NaN or inf peak is an error (sorted as largest it would shift a threshold by one rank, or make it NaN)
    v = _exp_peaks(400, 4, 2)
    v[3, 1] = bad
    with pytest.raises(ConfigError, match=match):
        dec.thresholds_from_peaks(v, 0.05, "sidak")


def test_tune_rejects_all_zero_residual():
    # an all-zero residual is an error (0 / 0 in the joint ratio would make every threshold NaN)
    v = _exp_peaks(400, 4, 3)
    v[:, 2] = 0.0
    for corr in ("joint", "sidak"):
        with pytest.raises(ConfigError, match="residual r2: every fault-free peak is 0"):
            dec.thresholds_from_peaks(v, 0.05, corr)
    v[:-3, 2] = 0.0
    v[-3:, 2] = 1.0  # only 3 nonzero peaks: the rank-5 threshold would be 0
    with pytest.raises(ConfigError, match="residual r2: its threshold"):
        dec.thresholds_from_peaks(v, 0.05, "sidak")


def test_min_exceed_promise_matches_behaviour():
    # the threshold is the m-th largest (m >= min_exceed): m runs at or above it, m - 1 strictly above (for
    # "joint" at most m - 1: the runs that set the normalization have a ratio of exactly 1, a possible tie)
    for corr, me in (("sidak", 5), ("bonferroni", 3), ("joint", 8)):
        need = dec.required_runs(0.05, 4, corr, min_exceed=me)
        v = _exp_peaks(need, 4, 4)
        r = dec.thresholds_from_peaks(v, 0.05, corr, min_exceed=me)
        if corr == "joint":
            s = np.max(v / (r.thresholds / r.info["joint_scale"]), axis=1)
            at_or_above, above = np.sum(s >= r.info["joint_scale"]), np.sum(np.any(v > r.thresholds, axis=1))
        else:
            at_or_above, above = (
                np.sum(v >= r.thresholds, axis=0).min(),
                np.sum(v > r.thresholds, axis=0).max(),
            )
        assert at_or_above >= me and r.exceedances >= me
        assert above == r.exceedances - 1 if corr != "joint" else above <= r.exceedances - 1


@pytest.mark.slow
@pytest.mark.parametrize(
    "correction,n,confidence", [("sidak", 900, 0.9), ("joint", 800, 0.9), ("joint", 800, 0.95)]
)
def test_confidence_mode_bounds_the_achieved_far(correction, n, confidence):
    # R independent tuning runs on Exp(1) peaks, each realized FAR in closed form. Default mode: on target on
    # average, above it in 38 % (sidak) / 48 % (joint) of runs. Tolerance mode: above it in at most 1 - confidence
    # of runs, up to Monte Carlo error (3 SE of R = 2000 Bernoulli draws: <= 0.020). Measured: sidak 0.9 -> 0.000
    # (union bound, conservative), joint 0.9 -> 0.1025 (0.099 predicted by the binomial), joint 0.95 -> 0.0375
    # (0.036); before the split calibration, joint 0.95 gave 0.092 (in-sample normalization).
    R, far = 2000, 0.05
    over, over_mean = 0, 0
    for i in range(R):
        v = _exp_peaks(n, 4, 10_000 + i)
        r = dec.thresholds_from_peaks(v, far, correction, confidence=confidence)
        over += _true_far(r.thresholds) > far
        if i < 400:
            over_mean += _true_far(dec.thresholds_from_peaks(v, far, correction).thresholds) > far
    se = math.sqrt(confidence * (1 - confidence) / R)
    assert over / R <= 1 - confidence + 3 * se, over / R
    assert over_mean / 400 > 0.3  # the default promise is only "on average"
    assert r.confidence == confidence and r.guarantee == f"FAR <= 0.05 with {100 * confidence:g} % confidence"
    assert r.info["confidence_achieved"] >= confidence


def test_confidence_mode_recorded_and_checked():
    v = _exp_peaks(900, 4, 5)
    r = dec.thresholds_from_peaks(v, 0.05, "joint")
    assert r.confidence is None and r.guarantee == "on average" == r.info["guarantee"]
    rc = dec.thresholds_from_peaks(v, 0.05, "joint", confidence=0.95)
    assert rc.info["training_far"] < r.info["training_far"] and rc.expected_far < r.expected_far
    assert rc.info["split"] == {"normalization_runs": 450, "calibration_runs": 450}
    for bad in (0.0, 1.0, 1.5, "x"):
        with pytest.raises(ConfigError, match="confidence"):
            dec.thresholds_from_peaks(v, 0.05, "joint", confidence=bad)


def _fa_table(k, n):
    """n fault-free flights, the first k with a false alarm at unit thresholds."""
    v = np.zeros((n, 4))
    v[:k, 0] = 2.0
    t = pd.DataFrame({f"r{j}_ppeak_pre": v[:, j] for j in range(4)})
    t["fault_sensor"], t["status"] = -1, "ok"
    return as_result(t)


@pytest.mark.parametrize(
    "k,n,verdict",
    [
        (4, 400, "pass"),
        (0, 30, "undersized"),
        (3, 30, "undersized"),
        (20, 400, "inconclusive"),
        (35, 400, "fail"),
        (0, 59, "pass"),
        (0, 58, "undersized"),
        (6, 30, "fail"),
    ],
)
def test_validate_far_verdict_is_one_sided(k, n, verdict):
    # the verdict is one-sided: 4/400 (safe: true FAR ~ 0.01) passes, 0/30 or 3/30 (too few to say anything)
    # do not (a two-sided "target inside the interval" test would say the opposite)
    v = dec.validate_far(_fa_table(k, n), [1.0] * 4, 0.05, method="clopper-pearson")
    assert v["verdict"] == verdict and v["passed"] == (verdict == "pass")
    assert v["confidence_far_le_target"] == (v["upper"] <= 0.05)
    assert v["undersized"] == (n < 59) and v["n_min"] == 59  # n_for_zero_events(0.05)
    lo, hi = st.beta.ppf(0.05, k, n - k + 1) if k else 0.0, st.beta.ppf(0.95, k + 1, n - k)
    assert v["lower"] == pytest.approx(lo, abs=1e-12) and v["upper"] == pytest.approx(hi, abs=1e-12)


def test_roc_auc_matches_mann_whitney_and_binormal():
    rng = np.random.default_rng(0)
    f0 = rng.normal(0, 1, 3000)
    f1 = rng.normal(1.0, 1, 3000)
    curve, auc = dec.roc_from_scores(f0, f1)
    u = st.mannwhitneyu(f1, f0).statistic
    assert auc == pytest.approx(u / (f0.size * f1.size), rel=1e-12)
    assert auc == pytest.approx(st.norm.cdf(1 / math.sqrt(2)), abs=0.015)  # binormal closed form
    assert dec.auc_trapezoid(curve["fpr"], curve["tpr"]) == pytest.approx(auc, abs=1e-9)
    assert curve["fpr"].iloc[0] == 0 and curve["tpr"].iloc[-1] == 1


def test_roc_from_alarms_grid():
    free = np.array([[1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 0, 0]], bool)  # fpr 0.75, 0.25, 0
    faulty = np.array([[1, 1, 1], [1, 1, 0], [1, 0, 0], [1, 1, 0]], bool)  # tpr 1, 0.75, 0.25
    curve, auc = dec.roc_from_alarms(free, faulty)
    pts = list(zip(curve["fpr"], curve["tpr"]))
    assert pts == [(0, 0), (0, 0.25), (0.25, 0.75), (0.75, 1), (1, 1)]
    assert auc == pytest.approx(0.25 * 0.5 + 0.5 * 0.875 + 0.25 * 1)


def test_minimum_detectable_logistic_fit_recovers_the_curve():
    # counts drawn from a known logistic curve in log-magnitude: the fitted MDF is close to the true one
    rng = np.random.default_rng(3)
    mags = np.array([0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2])
    a, b = 4.0, 6.0  # logit P = a + b log m: P = 0.95 at m = 0.84
    n = 400
    k = rng.binomial(n, 1 / (1 + np.exp(-(a + b * np.log(mags)))))
    cells = pd.DataFrame({"fault_sensor": 1, "fault_type": "bias", "magnitude": mags, "detected": k, "n": n})
    m = dec.minimum_detectable(cells, target=0.95, n_boot=400).iloc[0]
    true = math.exp((math.log(0.95 / 0.05) - a) / b)
    assert m["status"] == "fitted" and abs(m["mdf"] - true) < 0.05 * true
    assert m["mdf_lo"] < true < m["mdf_hi"] and m["mdf_lo"] < m["mdf"] < m["mdf_hi"]
    assert m["fit_p"] > 0.01 and m["cells_used"] == 8
    none = dec.minimum_detectable(cells.assign(detected=0)).iloc[0]
    assert math.isnan(none["mdf"]) and none["status"] == "never detected"


def test_minimum_detectable_one_noisy_top_cell_does_not_void_it():
    # the grid version required the observed rate >= target at every larger magnitude: one cell at the
    # largest magnitude below the target (a noisy 93/100) voided the MDF entirely
    cells = pd.DataFrame(
        {
            "fault_sensor": 0,
            "fault_type": "bias",
            "magnitude": [0.2, 0.4, 0.6, 0.8, 1.0],
            "detected": [2, 30, 90, 99, 93],
            "n": 100,
        }
    )
    m = dec.minimum_detectable(cells, target=0.95).iloc[0]
    assert m["status"] == "fitted" and 0.5 < m["mdf"] < 1.0, m["mdf"]
    assert math.isnan(m["grid_mdf"])  # the grid reading: a labelled column of its own


def test_minimum_detectable_ignores_cells_with_too_few_flights_and_splits_signs():
    # 0.3 and 0.4: every realization diverged (n = 0), 0.5 has 2 valid flights: none of them may count
    cells = pd.DataFrame(
        {
            "fault_sensor": 0,
            "fault_type": "bias",
            "magnitude": [0.1, 0.2, 0.3, 0.4, 0.5],
            "detected": [0, 40, 0, 0, 2],
            "n": [100, 100, 0, 0, 2],
        }
    )
    m = dec.minimum_detectable(cells, target=0.95, min_n=52).iloc[0]
    assert math.isnan(m["mdf"]) and m["status"] == "above grid" and m["cells_used"] == 2
    assert "0.3 (0 evaluable)" in m["excluded"] and "0.5 (2 evaluable)" in m["excluded"]
    both = pd.concat(
        [
            cells.assign(detected=[0, 50, 100, 100, 100], n=100),
            cells.assign(magnitude=-cells["magnitude"], detected=[0, 10, 60, 97, 100], n=100),
        ]
    )
    r = dec.minimum_detectable(both, target=0.95, min_n=52)
    assert sorted(r["sign"]) == [-1, 1]
    pos, neg = r[r["sign"] > 0].iloc[0], r[r["sign"] < 0].iloc[0]
    # m > 0 is separated (none at 0.1, half at 0.2, all from 0.3): bracketed; m < 0 is a fitted curve
    assert pos["status"] == "between grid points" and (pos["mdf_lo"], pos["mdf_hi"]) == (0.2, 0.3)
    assert 0.3 < neg["mdf"] <= 0.5  # a merged |m| curve would mix the two


def test_roc_equal_windows_gives_chance_auc():
    # positives and negatives from identically distributed residual traces scored over the SAME window
    # [onset, T] must give AUC ~ 0.5; negatives over the whole [eval_start, T] would not
    from lpvjax.evaluate.decisions import roc as report

    rng = np.random.default_rng(7)
    n, P, K, k_on = 2000, 4, 300, 100  # samples; onset at sample 100 of 300

    def flights(fault_sensor, onset):
        r = rng.exponential(1.0, size=(n, P, K))  # same law for "faulty" (undetectable fault) and fault-free
        tab = {
            "fault_sensor": fault_sensor,
            "onset": onset,
            "status": "ok",
            "fault_type": "bias",
            "magnitude": 0.01,
            "design": "A",
            "persistence": 1,
            "disturbance": np.nan,
            "threshold_scale": 1.0,
            "variant": "default",
            "detector": "gos",
        }
        for k in range(P):
            tab[f"r{k}_ppeak_pre"] = r[:, k, :k_on].max(axis=1)
            tab[f"r{k}_ppeak_post"] = r[:, k, k_on:].max(axis=1)
        return pd.DataFrame(tab)

    thr = np.ones(P)
    pos, neg = flights(1, 20.0), flights(-1, 20.0)  # the fault-free twin split at the same onset
    neg["fault_type"], neg["magnitude"] = "none", 0.0
    rows = []
    for t in (pos, neg):
        t["score_pre"], t["score_post"] = dec.scores(as_result(t), thr)
        rows.append(t)
    _, auc = report.roc_tables(pd.concat(rows, ignore_index=True))
    a = float(auc.loc[auc["metric"] == "auc", "value"].iloc[0])
    assert abs(a - 0.5) < 0.04, a
    # whole-flight peaks as negatives are longer-window maxima: AUC far below chance
    _, old = dec.roc_from_scores(np.fmax(neg["score_pre"], neg["score_post"]), pos["score_post"])
    assert old < 0.4, old
    # the twin's false alarms cover the whole flight (pre OR post), the tuning peak is the whole-flight one
    rn = as_result(neg)
    np.testing.assert_array_equal(dec.flight_ppeak(rn), np.fmax(rn.peaks.ppeak_pre, rn.peaks.ppeak_post))
    assert (
        dec.false_alarms(rn, np.full(P, 6.0)).sum()
        >= dec.false_alarms(
            as_result(neg.assign(**{f"r{k}_ppeak_post": 0.0 for k in range(P)})), np.full(P, 6.0)
        ).sum()
    )


def test_minimum_detectable_separated_rates_are_bracketed_not_pinned():
    # 40 % at 0.25, every flight from 0.5: the bounded slope would pin the crossing just above 0.25 with a tight
    # interval; the data only say it lies in (0.25, 0.5]
    cells = pd.DataFrame(
        {
            "fault_sensor": 0,
            "fault_type": "bias",
            "magnitude": [0.25, 0.5, 0.75, 1.0, 1.5],
            "detected": [38, 95, 96, 96, 95],
            "n": [95, 95, 96, 96, 95],
        }
    )
    m = dec.minimum_detectable(cells, target=0.95).iloc[0]
    assert m["status"] == "between grid points" and math.isnan(m["mdf"])
    assert (m["mdf_lo"], m["mdf_hi"]) == (0.25, 0.5)


def test_directional_rule_is_anchored_at_the_first_alarm_and_the_onset_one_is_the_oracle():
    """The primary directional decision reads the residuals after each column's first alarm (alarms.early);
    anchor="onset" reads the true-onset window (peaks.early): constructed so that the two windows point at
    different sensors, per threshold column; a result without the causal window is a clear error."""
    post = np.full((2, 4, 2), INF)
    post[0] = [[10.2, 10.5], [10.1, INF], [10.3, INF], [INF, INF]]  # detected in both columns
    post[1] = [[12.0, INF], [INF, INF], [12.1, INF], [12.2, INF]]  # detected in column 0 only
    res = _fake([(3, 10.0, "ok"), (1, 12.0, "ok")], np.full((2, 4, 2), INF), post)
    V = 1.0 - np.eye(4)  # a bias on sensor j moves every residual but r_j
    onset_resp = np.array([[5.0, 5.0, 5.0, 0.0], [5.0, 0.0, 5.0, 5.0]])  # points at sensors 3 and 1
    anchored = np.full((2, 4, 2), np.nan)
    anchored[0, :, 0] = [0.0, 5.0, 5.0, 5.0]  # the window after the alarm points at sensor 0
    anchored[0, :, 1] = [5.0, 5.0, 0.0, 5.0]  # column 1 (a later alarm): at sensor 2
    anchored[1, :, 0] = [5.0, 0.0, 5.0, 5.0]  # agrees with the onset window: sensor 1
    res.peaks = res.peaks._replace(early=onset_resp)
    res.alarms = res.alarms._replace(early=anchored)
    kw = {"incidence": GOS, "rule": "directional", "directions": V, "noise": (np.zeros(4), np.ones(4))}
    assert dec.decide(res, 0, **kw)["isolated"].tolist() == [0, 1]
    assert dec.decide(res, 1, **kw)["isolated"].tolist() == [2, dec.NONE]  # flight 1: no alarm in column 1
    assert dec.decide(res, 0, anchor="onset", **kw)["isolated"].tolist() == [3, 1]
    with pytest.raises(ConfigError, match="anchor"):
        dec.decide(res, 0, anchor="first", **kw)
    res.alarms = res.alarms._replace(early=None)  # a result without the alarm-anchored onset response
    with pytest.raises(ConfigError, match="alarm-anchored onset response"):
        dec.decide(res, 0, **kw)
    assert dec.decide(res, 0, anchor="onset", **kw)["isolated"].tolist() == [3, 1]
    assert dec.decide(res, 0, incidence=GOS)["isolated"].tolist() == [
        3,
        1,
    ]  # the window rule: alarm times only


def test_roc_negatives_are_the_cells_own_detectors_fault_free_flights():
    # two detectors score the same flights: the GOS separates (faulty scores 2, fault-free 0.5), the baseline
    # does not (both 1.0 on its own flights); pooling the fault-free flights of both would give the baseline an
    # AUC of 0.75 and the GOS a false-positive rate of 0 at the operating point from the baseline's flights
    from lpvjax.evaluate.decisions import roc

    base = {
        "status": "ok",
        "fault_type": "bias",
        "design": "A",
        "onset": 4.0,
        "persistence": 1,
        "disturbance": np.nan,
        "threshold_scale": 1.0,
        "variant": "default",
    }
    rows = []
    for det, free_score, faulty_score in (("gos", 0.5, 2.0), ("innovation", 1.0, 1.0)):
        for _ in range(10):
            rows.append(
                base | {"detector": det, "fault_sensor": -1, "magnitude": 0.0, "score_post": free_score}
            )
            rows.append(
                base | {"detector": det, "fault_sensor": 0, "magnitude": 0.1, "score_post": faulty_score}
            )
    _, aucs = roc.roc_tables(pd.DataFrame(rows))
    auc = aucs[aucs["metric"] == "auc"].set_index("detector")
    assert auc.loc["gos", "value"] == 1.0
    assert auc.loc["innovation", "value"] == 0.5  # ties: chance
    assert (auc["n"] == 20.0).all()  # 10 faulty + the detector's own 10 fault-free flights
