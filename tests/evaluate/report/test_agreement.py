"""``lpvjax compare --agreement``: flight-by-flight decisions and rate shifts of two sweeps (synthetic tables)."""

import numpy as np
import pandas as pd
import pytest
from cli_util import run_cli

from lpvjax.errors import ConfigError
from lpvjax.evaluate.report.agreement import agreement

CELL = {
    "fault_type": "bias",
    "fault_sensor": 1,
    "magnitude": 0.5,
    "onset": 20.0,
    "persistence": 1,
    "disturbance": np.nan,
    "threshold_scale": 1.0,
    "variant": "default",
    "detector": "gos",
}


def _sweep(folder, flips=(), rate=0.5, design="d1"):
    n = 100
    t = pd.DataFrame(
        {
            "realization": np.arange(n),
            "detected": np.arange(n) % 2 == 0,
            "isolated": np.where(np.arange(n) % 2 == 0, 1, -1),
            "pre_alarmed": False,
        }
        | CELL
    )
    t["design"] = design
    for i, col in flips:
        t.loc[i, col] = {"detected": not t.loc[i, col], "isolated": 3, "pre_alarmed": True}[col]
    (folder / "points").mkdir(parents=True)
    t.to_parquet(folder / "points" / "p.parquet")
    s = pd.DataFrame(
        [
            CELL
            | {
                "design": design,
                "detection_rate": rate,
                "detection_rate_lo": 0.4,
                "detection_rate_hi": 0.6,
                "delay_median": 1.0,
                "delay_median_lo": 0.5,
                "delay_median_hi": 1.5,
            }
        ]
    )
    s.to_csv(folder / "summary.csv", index=False)
    return folder


def test_counts_differing_flights_and_rate_shifts(tmp_path):
    a = _sweep(tmp_path / "a")
    same = agreement(a, _sweep(tmp_path / "b", design="d2"))
    assert same["flights"] == 100 and same["disagree"]["any"] == 0 and same["max_shift"]["rates"] == 0
    assert same["criterion_met"]
    b = _sweep(tmp_path / "c", flips=[(3, "detected"), (3, "isolated"), (7, "pre_alarmed")], rate=0.53)
    res = agreement(a, b)
    assert res["disagree"] == {"detected": 1, "isolated": 1, "pre_alarmed": 1, "any": 2}
    assert res["disagree_fraction"] == pytest.approx(0.02)
    assert res["max_shift"]["rates"] == pytest.approx(0.03 / 0.2) and res["max_shift"]["delays"] == 0
    assert not res["criterion_met"]
    assert res["worst_rate"]["metric"] == "detection_rate"


def test_cli_prints_the_criterion(tmp_path, capsys):
    a, b = _sweep(tmp_path / "a"), _sweep(tmp_path / "b", rate=0.5001)
    code, out, err = run_cli(["compare", a, b, "--agreement"], capsys)
    assert code == 0, err
    assert "100 paired flights in 1 cells" in out and out.rstrip().endswith(": met")


def test_unpaired_folders_are_refused(tmp_path):
    a = _sweep(tmp_path / "a")
    b = tmp_path / "b"
    b.mkdir()
    with pytest.raises(ConfigError, match="not a finished sweep folder"):
        agreement(a, b)


def test_sweeps_of_several_designs_pair_flights_design_by_design(tmp_path):
    """Two named designs with the same cells (a [designs] sweep): a flight pairs with the same design's flight of
    the other folder, not with the other design's (which decides differently on the same realization)."""

    def two_designs(folder):
        n = 50
        parts = []
        for name, det in (("paper", False), ("imu", True)):
            parts.append(
                pd.DataFrame(
                    {
                        "realization": np.arange(n),
                        "detected": det,
                        "isolated": 1 if det else -1,
                        "pre_alarmed": False,
                        "design": name,
                    }
                    | CELL
                )
            )
        (folder / "points").mkdir(parents=True)
        for i, t in enumerate(parts):
            t.to_parquet(folder / "points" / f"p{i}.parquet")
        rows = [
            CELL
            | {"design": name, "detection_rate": r, "detection_rate_lo": r - 0.05, "detection_rate_hi": r}
            for name, r in (("paper", 0.0), ("imu", 1.0))
        ]
        pd.DataFrame(rows).to_csv(folder / "summary.csv", index=False)
        return folder

    res = agreement(two_designs(tmp_path / "a"), two_designs(tmp_path / "b"))
    assert res["flights"] == 100 and res["disagree"]["any"] == 0 and res["max_shift"]["rates"] == 0
    other = _sweep(tmp_path / "c", design="paper")
    with pytest.raises(ConfigError, match="different designs"):
        agreement(tmp_path / "a", other)


def test_a_float32_rounded_delay_over_a_zero_width_interval_is_no_shift(tmp_path):
    """Every flight alarms 9 samples after a 20 s onset: the interval has zero width, and float32's 20.09 - 20 is
    0.0900002 s; that is no change, but a real change over zero width still is an infinite one."""

    def delays(folder, value):
        _sweep(folder)
        s = pd.read_csv(folder / "summary.csv")
        s["delay_median"], s["delay_median_lo"], s["delay_median_hi"] = value, 0.09, 0.09
        s.to_csv(folder / "summary.csv", index=False)
        return folder

    a = delays(tmp_path / "a", 0.09)
    f32 = float(np.float32(20.09) - np.float32(20.0))
    assert f32 != 0.09 and agreement(a, delays(tmp_path / "b", f32))["max_shift"]["delays"] == 0
    assert agreement(a, delays(tmp_path / "c", 0.1))["max_shift"]["delays"] == np.inf
