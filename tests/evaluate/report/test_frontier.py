"""The robustness-frontier rows and figure (lpvjax.evaluate.report.frontier), from hand-made tables."""

import math

import numpy as np
import pandas as pd

from lpvjax.evaluate.report.frontier import frontier_figure, frontier_rows

SENSORS = ["x", "y", "z", "psi"]


def _tables():
    fa = [
        {
            "metric": "false_alarm_rate",
            "fault_sensor": -1,
            "threshold_scale": 1.0,
            "onset": 20.0,
            "design": d,
            "variant": v,
            "value": c / 1000,
            "lo": c / 2000,
            "hi": c / 500 + 0.001,
            "count": c,
            "n": 1000,
        }
        for d, v, c in (
            ("paper", "nominal", 15),
            ("paper", "mass", 942),
            ("imu", "nominal", 10),
            ("imu", "mass", 10),
        )
    ]
    mdf = []
    for d, v, st in (
        ("paper", "nominal", "fitted"),
        ("paper", "mass", "no usable cells"),
        ("imu", "nominal", "below grid"),
        ("imu", "mass", "above grid"),
    ):
        for k in range(4):
            mdf.append(
                {
                    "design": d,
                    "variant": v,
                    "fault_sensor": k,
                    "sign": 1,
                    "status": st,
                    "mdf": 0.5 + 0.01 * k,
                    "mdf_lo": 0.4,
                    "mdf_hi": 0.6,
                    "min_magnitude": 0.1,
                    "max_magnitude": 1.5,
                }
            )
    return pd.DataFrame(fa), pd.DataFrame(mdf)


def test_rows_carry_rates_and_mdf_by_status():
    rows = frontier_rows(*_tables(), SENSORS).set_index(["design", "variant"])
    assert rows.loc[("paper", "mass"), "far"] == 0.942 and rows.loc[("imu", "mass"), "far_n"] == 1000
    assert rows.loc[("paper", "nominal"), "mdf_y"] == 0.51  # fitted: the fit
    assert math.isnan(rows.loc[("paper", "mass"), "mdf_x"])  # no usable cells: nothing
    assert rows.loc[("imu", "nominal"), "mdf_z"] == 0.1 and np.isneginf(
        rows.loc[("imu", "nominal"), "mdf_z_lo"]
    )
    assert np.isinf(rows.loc[("imu", "mass"), "mdf_x"]) and rows.loc[("imu", "mass"), "mdf_x_lo"] == 1.5


def test_figure_is_written(tmp_path):
    rows = frontier_rows(*_tables(), SENSORS)
    files = frontier_figure(rows, SENSORS, ["nominal", "mass"], 0.01, tmp_path / "frontier")
    assert {f.suffix for f in files} == {".png"} and all(f.stat().st_size > 1000 for f in files)
