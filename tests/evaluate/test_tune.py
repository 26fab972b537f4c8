"""Threshold tuning: fake-simulator logic checks and a small real-simulator held-out run."""

import json
import math

import numpy as np
import pytest

import lpvjax.evaluate as dec
from lpvjax.errors import ConfigError
from lpvjax.evaluate.tune import load_thresholds, tune, write_thresholds
from fakesim import FakeDesign, fake_runner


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


# ---------------------------------------------------------------- CLI (real simulator, tiny flights)

CLI_SC = ["--horizon", "12", "--eval-start", "5"]
CLI_FAR, CLI_N = 0.1, 60  # 60 >= ceil(5 / 0.1): the smallest run that may tune this target


def _err_line(capsys):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err  # one line
    return err


@pytest.fixture(scope="module")
def cli_thresholds(design_dir, tmp_path_factory):
    """`lpvjax tune` on tiny fault-free flights: (rc, stdout, path)."""
    import contextlib
    import io

    from lpvjax.cli.main import main

    path = tmp_path_factory.mktemp("tune") / "thr.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["tune", "--design", design_dir, "--n", str(CLI_N), "--seed", "3", "--far", str(CLI_FAR),
                   *CLI_SC, "--out", str(path)])
    return rc, buf.getvalue(), path


def test_cli_tune_writes_valid_json(cli_thresholds, default_design):
    rc, out, path = cli_thresholds
    assert rc == 0, out
    d = json.loads(path.read_text())  # valid JSON
    p = default_design.arrays["incidence"].shape[0]
    assert len(d["thresholds"]) == p and all(math.isfinite(t) and t > 0 for t in d["thresholds"])
    assert d["persistence"] == 1 and d["far_target"] == CLI_FAR and d["n"] == CLI_N and d["seed"] == 3
    assert d["design_hash"] == default_design.hash
    assert d["eval_start"] == 5.0 and d["horizon"] == 12.0
    v = d["validation"]
    assert v["n"] == CLI_N and v["seed"] == 4 and v["contains_target"]
    assert v["lo"] <= v["far"] <= v["hi"] and v["false_alarms"] == round(v["far"] * v["n"])
    assert v["alarm_array_false_alarms"] == v["false_alarms"]
    assert f"wrote {path}" in out and "inside" in out
    back = load_thresholds(path, default_design)  # what simulate/sweep read
    assert np.allclose(back["thresholds"], d["thresholds"])


@pytest.mark.parametrize("far", ["0", "1", "1.5", "-0.01"])
def test_cli_tune_far_outside_unit_interval(design_dir, tmp_path, capsys, far):
    from lpvjax.cli.main import main

    out = tmp_path / "thr.json"
    rc = main(["tune", "--design", design_dir, "--n", "100", "--far", far, *CLI_SC, "--out", str(out)])
    err = _err_line(capsys)
    assert rc == 2 and err.startswith("lpvjax: error: far:") and "(0, 1)" in err
    assert not out.exists()


def test_cli_tune_too_few_runs_says_how_many(design_dir, default_design, tmp_path, capsys):
    from lpvjax.cli.main import main

    p = default_design.arrays["incidence"].shape[0]
    out = tmp_path / "thr.json"
    for corr in ("joint", "bonferroni"):
        need = dec.required_runs(0.05, p, corr)
        rc = main(["tune", "--design", design_dir, "--n", str(need - 1), "--far", "0.05", "--correction", corr,
                   *CLI_SC, "--out", str(out)])
        err = _err_line(capsys)
        assert rc == 2 and f"need at least {need}" in err and f"{need - 1} fault-free runs" in err, err
    assert need == math.ceil(5 * p / 0.05)  # bonferroni: alpha = FAR / p
    assert not out.exists()


FAULT_TOML = """\
name = "tiny-bias"
horizon = 12.0
eval_start = 5.0

[[faults]]
type = "bias"
sensor = "y"
onset = 8.0
magnitude = 1.0
"""


def test_cli_simulate_with_thresholds_adds_decisions(cli_thresholds, design_dir, default_design, tmp_path, capsys):
    import pandas as pd

    from lpvjax.cli.main import main

    _, _, thr_path = cli_thresholds
    sc = tmp_path / "tiny.toml"
    sc.write_text(FAULT_TOML)
    out = tmp_path / "run"
    rc = main(["simulate", "--design", design_dir, "--scenario", str(sc), "--n", "12", "--seed", "5",
               "--thresholds", str(thr_path), "--no-progress", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    tab = pd.read_parquet(out / "realizations.parquet")
    assert {"false_alarm", "detected", "detection_time", "isolated"} <= set(tab.columns)
    assert len(tab) == 12
    thr = np.asarray(json.loads(thr_path.read_text())["thresholds"])
    p = thr.size
    ok = (tab["status"] == "ok").to_numpy()
    assert ok.any()
    pre = tab[[f"r{k}_ppeak_pre" for k in range(p)]].to_numpy() > thr
    post = tab[[f"r{k}_ppeak_post" for k in range(p)]].to_numpy() > thr
    # decisions agree with the exact ppeak rule at the file's thresholds (column 0)
    assert (tab["false_alarm"].to_numpy(bool) == (pre.any(axis=1) & ok)).all()
    assert (tab["detected"].to_numpy(bool) == (post.any(axis=1) & ok)).all()
    det = tab["detected"].to_numpy(bool)
    dt_ = tab["detection_time"].to_numpy(float)
    assert np.all(np.isfinite(dt_[det])) and np.all((dt_[det] >= 8.0) & (dt_[det] < 12.0))
    assert np.all(np.isnan(dt_[~det]))
    iso = tab["isolated"].to_numpy(int)
    assert np.all((iso >= dec.UNKNOWN) & (iso < p)) and np.all(iso[~det] == dec.NONE)
    run = json.loads((out / "run.json").read_text())
    assert run["threshold_file"]["path"] == str(thr_path)


def test_cli_simulate_threshold_count_mismatch_exit_2(design_dir, default_design, tmp_path, capsys):
    from lpvjax.cli.main import main

    p = default_design.arrays["incidence"].shape[0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"thresholds": [1.0] * (p - 1), "persistence": 1}))
    out = tmp_path / "run"
    rc = main(["simulate", "--design", design_dir, "--scenario", "fault-free", "--n", "4", *CLI_SC,
               "--thresholds", str(bad), "--no-progress", "--out", str(out)])
    err = _err_line(capsys)
    # one line naming the field and both counts (the shared reader checks the file before running)
    assert rc == 2 and "thresholds" in err and f"has {p - 1} thresholds" in err and f"has {p} residuals" in err, err
    assert not (out / "realizations.parquet").exists()
    # the sweep and tune-file readers refuse it the same way
    rc = main(["sweep", "--design", design_dir, "--thresholds", str(bad), "--no-progress",
               "--out", str(tmp_path / "sw")])
    err = _err_line(capsys)
    assert rc == 2 and f"{p - 1} thresholds but the design has {p} residuals" in err
