"""Fault-tolerance tables (lpvjax.evaluate.decisions.tolerance) on a hand-made decided table, checked by hand."""

import numpy as np
import pandas as pd

from lpvjax.evaluate.decisions.metrics import cell_metrics
from lpvjax.evaluate.decisions.tolerance import reconfiguring, tolerance_summary, tolerance_table

SENSORS = ["x", "y", "z", "psi"]


def _decided() -> pd.DataFrame:
    rows = []
    for variant, rmse, tilt, iso, status in (
        ("default", [1.0, 1.2, 0.8, 1.1], 0.7, np.nan, ["ok"] * 4),
        ("accommodate", [0.1, 0.3, 0.2, 9.0], 0.1, 0, ["ok"] * 3 + ["diverged"]),
    ):
        for i in range(4):
            rows.append(
                {
                    "variant": variant,
                    "realization": i,
                    "fault_sensor": 0,
                    "magnitude": 1.0,
                    "status": status[i],
                    "track_x_rmse_post": rmse[i],
                    "tilt_peak_post": tilt + 0.01 * i,
                    "tilt_peak_pre": 0.01,
                    "online_isolated": iso if (i != 2 or np.isnan(iso)) else 1,
                }
            )
    return pd.DataFrame(rows)


def test_tolerance_table_by_hand():
    t = tolerance_table(_decided(), SENSORS, ["x", "y", "z", "psi"], seed=0, n_boot=200)
    d = t.set_index("variant")
    assert d.loc["default", "n"] == 4 and d.loc["default", "diverged"] == 0
    assert np.isclose(d.loc["default", "rmse"], np.mean([1.0, 1.2, 0.8, 1.1]))
    assert np.isnan(d.loc["default", "online_correct"])
    # the diverged flight is left out of the means and of the pairs
    assert np.isclose(d.loc["accommodate", "diverged"], 0.25)
    assert np.isclose(d.loc["accommodate", "rmse"], np.mean([0.1, 0.3, 0.2]))
    assert np.isclose(d.loc["accommodate", "tilt"], np.mean([0.10, 0.11, 0.12]))
    assert np.isclose(d.loc["accommodate", "online_correct"], 2 / 3)  # flight 2 isolated sensor 1
    assert np.isclose(d.loc["accommodate", "d_rmse"], np.median([0.1 - 1.0, 0.3 - 1.2, 0.2 - 0.8]))
    text = tolerance_summary(
        t, reconfiguring({"accommodate": {"reconfigure": "accommodate"}}, ["default", "accommodate"])
    )
    assert "reconfigure = accommodate" in text and "reconfigure = off" in text


def test_cell_metrics_report_tilt_and_online_isolation():
    d = _decided()
    d["false_alarm"] = False
    d["detected"] = True
    d["isolated"] = 0
    d["detection_delay"] = 0.01
    d["fault_type"] = "bias"
    m = cell_metrics(d, by=["variant"], tracked=[])
    get = lambda v, k: m[(m["variant"] == v) & (m["metric"] == k)]  # noqa: E731
    assert np.isclose(get("accommodate", "tilt_peak")["value"].item(), np.mean([0.10, 0.11, 0.12]))
    assert np.isclose(get("accommodate", "online_correct_rate")["value"].item(), 2 / 3)
    assert get("default", "online_correct_rate").empty  # no supervisor in that loop


def test_tolerance_table_keeps_fault_types_apart_and_reads_the_gos_flights_only():
    """Two fault types of the same magnitude and a baseline detector flying the same realizations: one row per
    type and variant, paired on the GOS's flights (the regression of a sweep of every fault type)."""
    d = _decided()
    parts = [
        d.assign(fault_type="bias", detector="gos"),
        d.assign(fault_type="stuck", detector="gos"),
        d.assign(fault_type="bias", detector="cusum", track_x_rmse_post=99.0),
    ]
    t = tolerance_table(
        pd.concat(parts, ignore_index=True), SENSORS, ["x", "y", "z", "psi"], seed=0, n_boot=200
    )
    assert sorted(zip(t["fault_type"], t["variant"])) == [
        ("bias", "accommodate"),
        ("bias", "default"),
        ("stuck", "accommodate"),
        ("stuck", "default"),
    ]
    assert (t["rmse"] < 2).all()  # the baseline's rows (99) are not the GOS's flights
    assert np.allclose(
        t[t["variant"] == "accommodate"]["d_rmse"], np.median([0.1 - 1.0, 0.3 - 1.2, 0.2 - 0.8])
    )
