"""Simulated against real (lpvjax.evaluate.report.sim_to_real): the cells matched, the agreement rule, the
false-alarm comparison and the one-line errors of a folder that is not one sweep's prediction."""

import numpy as np
import pandas as pd
import pytest

from lpvjax.errors import ConfigError
from lpvjax.evaluate.report.replay_report import pooled_detection
from lpvjax.evaluate.report.sim_to_real import agreement, agreement_lines, load_predicted


def _summary(tmp_path, rows):
    cols = ["sensor", "fault_type", "fault_sensor", "magnitude", "detector", "detection_rate"]
    t = pd.DataFrame(rows, columns=cols)
    t["detection_rate_lo"] = t["detection_rate"] - 0.05
    t["detection_rate_hi"] = t["detection_rate"] + 0.05
    t["false_alarm_flights_per_hour"], t["false_alarm_flights_per_hour_lo"] = 1.2, 0.3
    t["false_alarm_flights_per_hour_hi"], t["n_valid"] = 3.1, 200
    t.to_csv(tmp_path / "summary.csv", index=False)
    return tmp_path


def test_a_cell_agrees_when_the_simulated_rate_is_inside_the_real_interval(tmp_path):
    folder = _summary(
        tmp_path,
        [
            ("x", "bias", 0, 0.1, "gos", 0.5),
            ("x", "bias", 0, 0.1, "cusum", 0.9),  # another detector: not the GOS's prediction
            ("y", "bias", 1, 0.1 + 1e-12, "gos", 0.9),  # the real 0.1 within rounding
            ("none", "none", -1, 0.0, "gos", np.nan),
        ],
    )
    pred = load_predicted(folder)
    injected = [  # two logs per cell: pooled 100/200 on x, 100/200 on y, and a cell the sweep lacks
        {"sensor": s, "fault_type": "bias", "magnitude": m, "valid": 100, "detected": 50, "isolated": 40}
        for s, m in (("x", 0.1), ("x", 0.1), ("y", 0.1), ("y", 0.1), ("z", 0.2), ("z", 0.2))
    ]
    table = agreement(pooled_detection(injected), pred)
    by = {r.sensor: r for r in table.itertuples()}
    assert by["x"].agrees is True and by["x"].sim_rate == 0.5
    assert by["y"].agrees is False and by["y"].sim_rate == 0.9
    assert np.isnan(by["z"].sim_rate) and not isinstance(by["z"].agrees, bool)
    md = "\n".join(agreement_lines(table, pred, real_alarms=2, real_hours=0.5, source="sweep"))
    assert "in 1 of 2 cells (50 %); 1 real cells have no simulated cell" in md
    assert "no: simulated higher" in md
    assert "**outside** the real interval" not in md  # 4 per hour [0.48, 14] holds the simulated 1.2


def test_a_folder_without_a_summary_or_with_a_cell_twice_is_a_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match=r"--predicted .*summary\.csv.*give a sweep's output folder"):
        load_predicted(tmp_path)
    _summary(tmp_path, [("x", "bias", 0, 0.1, "gos", 0.5), ("x", "bias", 0, 0.1, "gos", 0.6)])
    with pytest.raises(ConfigError, match=r"the cell bias x 0.1 is in several rows"):
        load_predicted(tmp_path)


def test_the_pooled_interval_resamples_the_logs_not_the_overlapping_onsets():
    """Two logs at 10 % and 90 %: resampling the logs gives 0.1, 0.5 or 0.9 (each extreme with probability 1/4),
    so the 95 % interval is [0.1, 0.9] -- not the Wilson interval of 200 independent trials, [0.43, 0.57]."""
    injected = [
        {"sensor": "x", "fault_type": "bias", "magnitude": 0.1, "valid": 100, "detected": k, "isolated": k}
        for k in (10, 90)
    ]
    g = pooled_detection(injected).iloc[0]
    assert g["detected_rate"] == 0.5 and g["logs"] == 2
    assert (g["detected_lo"], g["detected_hi"]) == (0.1, 0.9)
