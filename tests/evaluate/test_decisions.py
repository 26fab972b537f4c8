"""Decisions on constructed signatures and alarm arrays; tuning on synthetic peaks."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

import lpvjax.evaluate as dec
from lpvjax.evaluate.roc import auc_trapezoid
from lpvjax.evaluate.thresholds import false_alarms, flight_ppeak
from fakesim import as_result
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


def _fake(rows, pre, post):
    """A SimResult-like object: rows of (fault_sensor, onset, status); alarms (N, p, J)."""
    n = len(rows)
    table = pd.DataFrame({
        "realization": np.arange(n),
        "fault_sensor": [r[0] for r in rows],
        "fault_type": ["bias" if r[0] >= 0 else "none" for r in rows],
        "magnitude": [1.0 if r[0] >= 0 else 0.0 for r in rows],
        "onset": [r[1] for r in rows],
        "end": INF,
        "status": [r[2] for r in rows],
    })
    pre, post = np.asarray(pre, float), np.asarray(post, float)
    p = pre.shape[1]
    for k in range(p):
        table[f"r{k}_ppeak_pre"] = 0.0
        table[f"r{k}_ppeak_post"] = 0.0
    alarms = {"thresholds": np.ones((p, pre.shape[2])), "first_alarm_pre": pre, "first_alarm_post": post,
              "alarm_time_pre": np.zeros_like(pre)}
    res = as_result(table, alarms=alarms)
    res.meta.update({"incidence": GOS, "eval_start": 2.0})
    return res


def test_decide_constructed():
    # 4 realizations, p = 4, J = 2 threshold columns (column 1 = higher threshold: fewer alarms)
    pre = np.full((4, 4, 2), INF)
    post = np.full((4, 4, 2), INF)
    pre[1, 3, 0] = 4.0                                  # false alarm at column 0 only
    post[0, :, 0] = [10.2, 10.5, INF, 11.0]             # sensor-2 fault, isolated
    post[0, :, 1] = [10.8, INF, INF, INF]               # higher threshold: unknown
    post[1, :, 0] = [20.0, INF, 20.1, 20.3]             # sensor-1 fault, isolated
    post[2, :, 0] = [7.0, 7.0, 7.0, 7.0]                # diverged: ignored
    post[3, :, 0] = [9.0, 9.0, 9.0, 9.0]                # fault-free: the post window is empty
    rows = [(2, 10.0, "ok"), (1, 15.0, "ok"), (0, 5.0, "diverged"), (-1, INF, "ok")]
    r = _fake(rows, pre, post)
    d = dec.decide(r, 0, window=1.0)
    assert d["false_alarm"].tolist() == [False, True, False, False]
    assert d["detected"].tolist() == [True, True, False, False]
    assert d["detection_time"].iloc[0] == pytest.approx(10.2)
    assert d["detection_delay"].iloc[1] == pytest.approx(5.0)
    assert math.isnan(d["detection_time"].iloc[3])
    assert d["isolated"].tolist() == [2, 1, dec.NONE, dec.NONE]
    assert d["signature"].iloc[0] == "1101"
    d1 = dec.decide(r, 1, window=1.0)
    assert d1["isolated"].iloc[0] == dec.UNKNOWN and not d1["false_alarm"].iloc[1]
    assert "false_alarm" not in r.table.columns  # input untouched
    with pytest.raises(ConfigError, match="threshold_column"):
        dec.decide(r, 5)
    r.meta = {}
    with pytest.raises(ConfigError, match="incidence"):
        dec.decide(r, 0)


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
    a = 1 - 0.95 ** 0.25
    m = math.floor(a * 4001)
    assert res.alpha_per_residual == pytest.approx(a)
    for k in range(4):
        v = t.peaks.ppeak_pre[:, k]
        assert np.sum(v > res.thresholds[k]) == m - 1   # m-th largest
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
    assert need == math.ceil(5 / (1 - 0.99 ** 0.25))
    with pytest.raises(ConfigError, match=rf"need at least {need}"):
        dec.tune_thresholds(t, far=0.01)
    for bad in (0.0, 1.0, -0.1, "x"):
        with pytest.raises(ConfigError, match="far"):
            dec.tune_thresholds(t, far=bad)
    with pytest.raises(ConfigError, match="correction"):
        dec.tune_thresholds(t, far=0.2, correction="holm")
    with pytest.raises(ConfigError, match="thresholds"):
        dec.validate_far(t, [1.0, 2.0], 0.1)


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
    free = np.array([[1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 0, 0]], bool)     # fpr 0.75, 0.25, 0
    faulty = np.array([[1, 1, 1], [1, 1, 0], [1, 0, 0], [1, 1, 0]], bool)   # tpr 1, 0.75, 0.25
    curve, auc = dec.roc_from_alarms(free, faulty)
    pts = list(zip(curve["fpr"], curve["tpr"]))
    assert pts == [(0, 0), (0, 0.25), (0.25, 0.75), (0.75, 1), (1, 1)]
    assert auc == pytest.approx(0.25 * 0.5 + 0.5 * 0.875 + 0.25 * 1)


def test_minimum_detectable():
    cells = pd.DataFrame({"fault_sensor": 1, "fault_type": "bias",
                          "magnitude": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
                          "detected": [10, 97, 60, 99, 100, 100], "n": 100})
    m = dec.minimum_detectable(cells, target=0.95).iloc[0]
    assert m["mdf"] == 0.4              # 0.2 passes but 0.3 does not: not yet reliably
    # Wilson bounds decide mdf_lo / mdf_hi; check them with the formula
    from lpvjax.evaluate.stats import wilson_interval
    lo99, _ = wilson_interval(99, 100)
    assert (m["mdf_hi"] == 0.4) == (lo99 >= 0.95)
    assert m["mdf_lo"] <= m["mdf"] <= (m["mdf_hi"] if not math.isnan(m["mdf_hi"]) else np.inf)
    none = dec.minimum_detectable(cells.assign(detected=5)).iloc[0]
    assert math.isnan(none["mdf"])


def test_minimum_detectable_ignores_cells_without_valid_realizations():
    # 0.3 and 0.4: every realization diverged (n = 0); their vacuous [0, 1] interval must not count
    cells = pd.DataFrame({"fault_sensor": 0, "fault_type": "bias", "magnitude": [0.1, 0.2, 0.3, 0.4],
                          "detected": [0, 40, 0, 0], "n": [100, 100, 0, 0]})
    m = dec.minimum_detectable(cells, target=0.95).iloc[0]
    assert math.isnan(m["mdf"]) and math.isnan(m["mdf_lo"]) and math.isnan(m["mdf_hi"])
    ok = dec.minimum_detectable(cells.assign(detected=[0, 100, 100, 100], n=100), target=0.95).iloc[0]
    assert ok["mdf"] == 0.2  # the same grid with valid cells does reach the target


def test_roc_equal_windows_gives_chance_auc():
    # positives and negatives from identically distributed residual traces scored over the SAME window
    # [onset, T] must give AUC ~ 0.5; the old windowing (negatives over the whole [eval_start, T]) did not
    from lpvjax.evaluate import roc as report

    rng = np.random.default_rng(7)
    n, P, K, k_on = 2000, 4, 300, 100            # samples; onset at sample 100 of 300

    def flights(fault_sensor, onset):
        r = rng.exponential(1.0, size=(n, P, K))  # same law for "faulty" (undetectable fault) and fault-free
        tab = {"fault_sensor": fault_sensor, "onset": onset, "status": "ok", "fault_type": "bias",
               "magnitude": 0.01, "design": "A", "persistence": 1, "disturbance": np.nan, "threshold_scale": 1.0}
        for k in range(P):
            tab[f"r{k}_ppeak_pre"] = r[:, k, :k_on].max(axis=1)
            tab[f"r{k}_ppeak_post"] = r[:, k, k_on:].max(axis=1)
        return pd.DataFrame(tab)

    thr = np.ones(P)
    pos, neg = flights(1, 20.0), flights(-1, 20.0)   # the fault-free twin split at the same onset
    neg["fault_type"], neg["magnitude"] = "none", 0.0
    rows = []
    for t in (pos, neg):
        t["score_pre"], t["score_post"] = dec.scores(as_result(t), thr)
        rows.append(t)
    _, auc = report.roc_tables(pd.concat(rows, ignore_index=True))
    a = float(auc.loc[auc["metric"] == "auc", "value"].iloc[0])
    assert abs(a - 0.5) < 0.04, a
    # the old negatives (whole-flight peak) are longer-window maxima: AUC far below chance
    _, old = dec.roc_from_scores(np.fmax(neg["score_pre"], neg["score_post"]), pos["score_post"])
    assert old < 0.4, old
    # the twin's false alarms cover the whole flight (pre OR post), the tuning peak is the whole-flight one
    rn = as_result(neg)
    np.testing.assert_array_equal(dec.flight_ppeak(rn), np.fmax(rn.peaks.ppeak_pre, rn.peaks.ppeak_post))
    assert dec.false_alarms(rn, np.full(P, 6.0)).sum() >= dec.false_alarms(
        as_result(neg.assign(**{f"r{k}_ppeak_post": 0.0 for k in range(P)})), np.full(P, 6.0)).sum()
