"""Cell metrics on a constructed decided table, checked by independent counting."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

from lpvjax.evaluate.decisions import metrics
from lpvjax.evaluate.decisions.isolation import NONE, PRE_ALARMED, UNKNOWN


def _decided():
    rng = np.random.default_rng(0)
    rows = []
    # fault-free cell: 40 flights, 3 false alarms, 2 diverged
    for i in range(40):
        rows.append(
            dict(
                fault_sensor=-1,
                fault_type="none",
                magnitude=0.0,
                onset=np.inf,
                status="diverged" if i < 2 else "ok",
                false_alarm=2 <= i < 5,
                detected=False,
                detection_delay=np.nan,
                isolated=NONE,
            )
        )
    # sensor-1 bias, magnitude 0.5: 30 flights, 24 detected: 20 correct, 3 unknown, 1 wrong; 1 nonfinite
    for i in range(30):
        det = i < 24
        iso = 1 if i < 20 else (UNKNOWN if i < 23 else (2 if i < 24 else NONE))
        rows.append(
            dict(
                fault_sensor=1,
                fault_type="bias",
                magnitude=0.5,
                onset=20.0,
                status="nonfinite" if i == 29 else "ok",
                false_alarm=i == 0,
                detected=det,
                detection_delay=rng.exponential(1.0) if det else np.nan,
                isolated=iso,
            )
        )
    t = pd.DataFrame(rows)
    t["track_x_rmse_pre"] = rng.uniform(0.1, 0.2, len(t))
    t["track_x_rmse_post"] = np.where(t["fault_sensor"] >= 0, t["track_x_rmse_pre"] + 0.5, np.nan)
    t["track_x_peak_pre"] = 2 * t["track_x_rmse_pre"]
    t["track_x_peak_post"] = 2 * t["track_x_rmse_post"]
    return t


def _get(m, metric, **key):
    sel = m["metric"] == metric
    for k, v in key.items():
        sel &= m[k] == v
    assert sel.sum() == 1, (metric, key)
    return m.loc[sel].iloc[0]


def test_rates_counts_and_intervals():
    t = _decided()
    m = metrics.cell_metrics(t, level=0.9, method="clopper-pearson", eval_start=5.0, horizon=60.0, n_boot=300)
    free, faulty = dict(fault_sensor=-1), dict(fault_sensor=1)
    assert _get(m, "n_diverged", **free)["value"] == 2 and _get(m, "n_valid", **free)["value"] == 38
    assert _get(m, "n_nonfinite", **faulty)["value"] == 1
    fa = _get(m, "false_alarm_rate", **free)
    assert (fa["count"], fa["n"]) == (3, 38)
    assert fa["lo"] == pytest.approx(st.beta.ppf(0.05, 3, 36)) and fa["hi"] == pytest.approx(
        st.beta.ppf(0.95, 4, 35)
    )
    # per hour: 3 events over 38 flights x 55 s; Garwood bounds from chi2
    ph = _get(m, "false_alarm_flights_per_hour", **free)
    hours = 38 * 55 / 3600
    assert ph["n"] == pytest.approx(hours) and ph["value"] == pytest.approx(3 / hours)
    assert ph["hi"] == pytest.approx(st.chi2.ppf(0.95, 8) / 2 / hours)
    # the faulty cell: exposure is onset - eval_start = 15 s for each of 29 valid flights
    assert _get(m, "false_alarm_flights_per_hour", **faulty)["n"] == pytest.approx(29 * 15 / 3600)
    div = _get(m, "diverged_rate", **free)  # loss of control: diverged / all flights of the cell
    assert (div["count"], div["n"]) == (2, 40) and div["lo"] < 0.05 < div["hi"]
    dr = _get(m, "detection_rate", **faulty)
    assert (dr["count"], dr["n"]) == (24, 29)  # the nonfinite (undetected) one excluded
    assert _get(m, "missed_detection_rate", **faulty)["count"] == 5
    assert _get(m, "isolation_accuracy", **faulty)[["count", "n"]].tolist() == [20, 24]
    assert _get(m, "unknown_rate", **faulty)["count"] == 3
    assert _get(m, "misisolation_rate", **faulty)["count"] == 1
    assert _get(m, "correct_isolation_rate", **faulty)["n"] == 29
    with pytest.raises(Exception, match="detection_rate"):
        _get(m, "detection_rate", **free)  # no detection rate for a fault-free cell


def test_delays_and_tracking():
    t = _decided()
    m = metrics.cell_metrics(t, n_boot=500, seed=1, tracked=["x"])
    v = t[(t.fault_sensor == 1) & (t.status == "ok")]
    d = v["detection_delay"].dropna().to_numpy()
    med = _get(m, "delay_median", fault_sensor=1)
    assert med["value"] == pytest.approx(np.median(d)) and med["lo"] <= med["value"] <= med["hi"]
    assert _get(m, "delay_p90", fault_sensor=1)["value"] == pytest.approx(np.quantile(d, 0.9))
    assert _get(m, "delay_max", fault_sensor=1)["value"] == pytest.approx(d.max())
    dev = _get(m, "track_x_rmse_dev", fault_sensor=1)
    assert dev["value"] == pytest.approx(0.5) and dev["n"] == 29
    assert _get(m, "track_x_peak_dev", fault_sensor=1)["value"] == pytest.approx(1.0)
    free = t[(t.fault_sensor == -1) & (t.status == "ok")]
    assert _get(m, "track_x_rmse", fault_sensor=-1)["value"] == pytest.approx(free["track_x_rmse_pre"].mean())
    assert _get(m, "track_x_rmse", fault_sensor=1)["value"] == pytest.approx(v["track_x_rmse_post"].mean())


def test_confusion_and_wide():
    t = _decided()
    c = metrics.confusion(t, by=(), n_sensors=4)

    def get(tr, de):
        return int(c[(c["true"] == tr) & (c["decided"] == de)]["count"].iloc[0])

    assert get(1, 1) == 20 and get(1, UNKNOWN) == 3 and get(1, 2) == 1 and get(1, NONE) == 5
    assert get(-1, NONE) == 38 and get(1, 0) == 0
    assert (
        get(-1, metrics.LOST) == 2 and get(1, metrics.LOST) == 1
    )  # diverged / non-finite flights: own column
    assert c["count"].sum() == 40 + 30
    w = metrics.confusion_wide(c, labels=["x", "y", "z", "psi"])
    assert w.loc["y", "y"] == 20 and w.loc["fault-free", "none"] == 38
    assert (
        list(w.columns)[-4:] == ["none", "unknown", "pre-alarmed", "diverged"] and w.loc["y", "diverged"] == 1
    )
    m = metrics.cell_metrics(t, n_boot=200)
    wd = metrics.wide(m, metrics.DEFAULT_BY)
    assert len(wd) == 2 and {"detection_rate", "detection_rate_lo", "detection_rate_hi"} <= set(wd.columns)


def test_claims_flag_too_few():
    t = _decided()
    m = metrics.cell_metrics(t, n_boot=100)
    c = metrics.claims(m, metrics.DEFAULT_BY, detection_target=0.8, far_target=0.05)
    det = c[c["claim"].str.startswith("detection")].iloc[0]
    # 24/29 = 0.83 with a Wilson interval straddling 0.8
    assert det["verdict"] == "too few realizations" and det["n_needed"] > 29
    assert set(c["claim"]) == {"detection_rate >= 0.8", "false_alarm_rate <= 0.05"}


def test_far_claim_only_on_fault_free_cells():
    # the faulty cell's false alarms (1 of 29, pre-onset window only) must not be judged against the per-flight target
    m = metrics.cell_metrics(_decided(), n_boot=100)
    assert (
        _get(m, "false_alarm_rate", fault_sensor=1)["count"] == 1
    )  # the metric exists for the faulty cell ...
    c = metrics.claims(m, metrics.DEFAULT_BY, detection_target=0.8, far_target=0.05)
    fa = c[c["claim"].str.startswith("false_alarm")]
    assert list(fa["fault_sensor"]) == [-1]  # ... but only the fault-free cell carries the claim
    assert fa["estimate"].iloc[0] == pytest.approx(3 / 38)


def test_pre_alarmed_flights_are_their_own_category():
    t = _decided()
    t["pre_alarmed"] = (t["fault_sensor"] >= 0) & t["false_alarm"]  # flight 0: false alarm before onset
    t.loc[t["pre_alarmed"], "isolated"] = PRE_ALARMED
    m = metrics.cell_metrics(t, n_boot=100)
    assert _get(m, "n_pre_alarmed", fault_sensor=1)["value"] == 1
    dr = _get(m, "detection_rate", fault_sensor=1)
    assert (dr["count"], dr["n"]) == (23, 28)  # neither a detection nor a miss
    iso = {
        k: _get(m, k, fault_sensor=1)["count"]
        for k in ("isolation_accuracy", "unknown_rate", "misisolation_rate")
    }
    assert sum(iso.values()) == dr["count"]  # correct + unknown + mis-isolated = detected
    c = metrics.confusion(t, by=(), n_sensors=4)
    assert int(c[(c["true"] == 1) & (c["decided"] == PRE_ALARMED)]["count"].iloc[0]) == 1


def test_claims_add_up_to_the_cells():
    t = _decided()
    lost = t[t["fault_sensor"] == 1].assign(
        magnitude=2.0, status="diverged"
    )  # a cell where every flight diverged
    few = t[t["fault_sensor"] == 1].assign(magnitude=3.0)
    few.loc[few.index[3:], "status"] = "diverged"  # 3 valid flights of 30
    m = metrics.cell_metrics(pd.concat([t, lost, few], ignore_index=True), n_boot=100)
    c = metrics.claims(m, metrics.DEFAULT_BY, detection_target=0.8, far_target=0.05)
    assert len(c) == 4 == len(m[m["metric"] == "n_total"])  # every cell once, the diverged ones included
    v = c.set_index("magnitude")["verdict"]
    assert v[2.0] == "too few valid flights" and v[3.0] == "too few valid flights"
    assert c.set_index("magnitude").loc[2.0, "n_diverged"] == 30
    fixed = metrics.claims(m, metrics.DEFAULT_BY, detection_target=0.8, far_target=None)
    assert fixed.set_index("fault_sensor").loc[-1, "verdict"] == "no claim"
    assert metrics.claim_min_n(0.95) == 52


def test_other_rules_only_where_the_detector_decides_by_them():
    # a baseline's flights have no `isolated_earliest` (NaN after the concat with the GOS's):
    # no cast warning and no 0.0 accuracy, only the GOS's rate
    import warnings

    g = _decided().assign(detector="gos")
    g["isolated_earliest"] = g["isolated"]
    b = _decided().assign(detector="innovation")
    t = pd.concat([g, b], ignore_index=True)
    assert t.loc[t.detector == "innovation", "isolated_earliest"].isna().all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = metrics.cell_metrics(t, by=["detector", "fault_sensor"], n_boot=100)
    assert _get(m, "isolation_accuracy_earliest", detector="gos", fault_sensor=1)["count"] == 20
    sel = (m.metric == "isolation_accuracy_earliest") & (m.detector == "innovation")
    assert not sel.any()


def test_confusion_counts_only_detected_flights_as_decisions():
    # an undetected flight whose rule read a sensor decided nothing
    t = _decided()
    undet = (t.fault_sensor == 1) & ~t.detected & (t.status == "ok")
    t.loc[undet, "isolated"] = 1
    c = metrics.confusion(t, by=(), n_sensors=4)
    get = lambda tr, de: int(c[(c["true"] == tr) & (c["decided"] == de)]["count"].iloc[0])  # noqa: E731
    assert get(1, 1) == 20 and get(1, NONE) == 5
    m = metrics.cell_metrics(t, n_boot=100)
    assert get(1, 1) == _get(m, "isolation_accuracy", fault_sensor=1)["count"]


def test_other_rules_of_a_baseline_cell_without_evaluable_flights():
    # a cell whose flights all diverged: the GOS keeps its (empty) rate, a baseline has none
    g = _decided().assign(detector="gos", status="diverged")
    g["isolated_earliest"] = g["isolated"]
    t = pd.concat([g, _decided().assign(detector="innovation", status="diverged")], ignore_index=True)
    m = metrics.cell_metrics(t, by=["detector", "fault_sensor"], n_boot=100)
    assert _get(m, "isolation_accuracy_earliest", detector="gos", fault_sensor=1)["n"] == 0
    assert not ((m.metric == "isolation_accuracy_earliest") & (m.detector == "innovation")).any()


def test_lost_control_counts_diverged_and_far_off_flights():
    """A flight that ended far from the reference lost control even when it never diverged; it keeps its place in
    the other rates (a detection is still a detection)."""
    t = _decided()
    faulty = t.index[t["fault_sensor"] == 1]
    far = faulty[:3]  # three valid faulty flights sink 10 m and 1 mm below the reference after onset
    t.loc[far, "track_x_peak_post"] = metrics.LOSS_OF_CONTROL + 1e-3
    t.loc[faulty[3], "track_x_peak_post"] = metrics.LOSS_OF_CONTROL  # at the bound: not lost
    lost = metrics.lost_control(t, ["x", "psi"])
    assert lost.sum() == 2 + 3  # the two diverged fault-free flights and the three far-off ones
    assert not lost[t["status"] == "nonfinite"].any()
    m = metrics.cell_metrics(t, tracked=["x"])
    lc = _get(m, "lost_control_rate", fault_sensor=1)
    assert (lc["count"], lc["n"]) == (3, 30) and lc["lo"] < 0.1 < lc["hi"]
    assert _get(m, "lost_control_rate", fault_sensor=-1)["count"] == 2
    assert _get(m, "detection_rate", fault_sensor=1)["count"] == 24  # unchanged by the loss of control
    # a tracked output that is not a position (psi, rad) never counts
    t2 = t.assign(track_psi_peak_post=1e3)
    assert metrics.lost_control(t2, ["psi"]).sum() == 2
