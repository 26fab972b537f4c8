"""Threshold tuning: fake-simulator logic checks and a small real-simulator held-out run."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lpvjax import decisions as dec
from lpvjax.errors import ConfigError
from lpvjax.tune import load_thresholds, tune, write_thresholds
from tests.fakesim import FakeDesign, fake_runner


def test_tune_fake_payload_and_roundtrip(tmp_path):
    d = FakeDesign()
    pay = tune(d, 600, 0, 0.05, persistence=2, runner=fake_runner, scenario={"horizon": 30.0, "eval_start": 2.0})
    assert pay["persistence"] == 2 and pay["n"] == 600 and pay["design_hash"] == d.hash
    assert len(pay["thresholds"]) == 4 and pay["eval_start"] == 2.0
    v = pay["validation"]
    assert v["seed"] == 1 and v["n"] == 600 and v["contains_target"]
    assert v["alarm_array_false_alarms"] == v["false_alarms"]  # ppeak rule == simulator's alarm arrays
    write_thresholds(tmp_path / "t.json", pay)
    back = load_thresholds(tmp_path / "t.json", d)
    assert np.allclose(back["thresholds"], pay["thresholds"])


def test_tune_errors_before_simulating(tmp_path):
    calls = []
    runner = lambda *a, **k: calls.append(1) or fake_runner(*a, **k)
    with pytest.raises(ConfigError, match=r"need at least 500"):
        tune(FakeDesign(), 100, 0, 0.01, runner=runner)
    with pytest.raises(ConfigError, match="far"):
        tune(FakeDesign(), 100, 0, 1.2, runner=runner)
    with pytest.raises(ConfigError, match="validate_seed"):
        tune(FakeDesign(), 600, 0, 0.05, validate_seed=0, runner=runner)
    assert calls == []


def test_load_thresholds_checks(tmp_path):
    p = tmp_path / "t.json"
    p.write_text(json.dumps({"thresholds": [1.0, 2.0, 3.0], "persistence": 1}))
    with pytest.raises(ConfigError, match="3 thresholds but the design has 4 residuals"):
        load_thresholds(p, FakeDesign())
    p.write_text(json.dumps({"thresholds": [1.0, "a", 3.0, 4.0]}))
    with pytest.raises(ConfigError, match="list of numbers"):
        load_thresholds(p)
    with pytest.raises(ConfigError, match="not found"):
        load_thresholds(tmp_path / "missing.json")


@pytest.mark.slow
def test_tuned_far_holds_on_held_out_seeds_real_simulator(default_design):
    d = default_design
    sc = {"horizon": 15.0, "eval_start": 5.0}
    pay = tune(d, 400, 11, 0.05, correction="joint", validate_n=400, scenario=sc)
    v = pay["validation"]
    assert v["contains_target"], v
    assert v["alarm_array_false_alarms"] == v["false_alarms"]
    assert abs(pay["training"]["training_far"] - (math.floor(0.05 * 401) - 1) / 400) < 1e-12
