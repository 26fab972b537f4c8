"""Threshold tuning: fake-simulator logic checks and a small real-simulator held-out run."""

import json
import math

import numpy as np
import pytest
from fakesim import FakeDesign, fake_runner

import lpvjax.evaluate as dec
from lpvjax.errors import ConfigError
from lpvjax.evaluate.decisions.tune import Thresholds, TuneRequest, load_thresholds, tune, write_thresholds


def test_tune_fake_payload_and_roundtrip(tmp_path):
    d = FakeDesign()
    pay = tune(
        d,
        TuneRequest(600, 0, 0.05, persistence=2, scenario={"horizon": 30.0, "eval_start": 2.0}),
        runner=fake_runner,
    )
    assert pay["persistence"] == 2 and pay["n"] == 600 and pay["design_hash"] == d.hash
    assert len(pay["thresholds"]) == 4 and pay["eval_start"] == 2.0
    v = pay["validation"]
    assert v["seed"] == 1 and v["n"] == 600 and v["contains_target"]
    assert v["alarm_array_false_alarms"] == v["false_alarms"]  # ppeak rule == simulator's alarm arrays
    write_thresholds(tmp_path / "t.json", pay)
    back = load_thresholds(tmp_path / "t.json", d)
    assert np.allclose(back["thresholds"], pay["thresholds"])


def test_tune_records_a_calibration_curve():
    # the held-out check at several targets (thresholds re-tuned on the same tuning flights): more than one
    # point for the calibration figure, the operating target among them
    pay = tune(
        FakeDesign(),
        TuneRequest(800, 0, 0.05, scenario={"horizon": 30.0, "eval_start": 2.0}),
        runner=fake_runner,
    )
    cal = pay["calibration"]
    targets = [c["target"] for c in cal]
    assert len(cal) >= 3 and 0.05 in targets and targets == sorted(targets)
    at = cal[targets.index(0.05)]
    assert (at["false_alarms"], at["n"]) == (pay["validation"]["false_alarms"], pay["validation"]["n"])
    assert all(c["lo"] <= c["far"] <= c["hi"] for c in cal)
    fars = [c["far"] for c in cal]
    assert fars == sorted(fars)  # a higher target: lower thresholds, more false alarms on the same flights


def test_tune_errors_before_simulating(tmp_path):
    calls = []

    def runner(*a, **k):
        calls.append(1)
        return fake_runner(*a, **k)

    need = dec.required_runs(
        0.01, 4, "joint"
    )  # joint rank floor(0.01 (n + 1)) >= 5; the Šidák step rank >= 1
    assert need == 499
    with pytest.raises(ConfigError, match=rf"need at least {need}"):
        tune(FakeDesign(), TuneRequest(100, 0, 0.01), runner=runner)
    need95 = dec.required_runs(0.05, 4, "joint", confidence=0.95)
    assert need95 > dec.required_runs(0.05, 4, "joint")
    with pytest.raises(
        ConfigError,
        match=rf"need at least {need95} .*95 % confidence|95 % confidence.*need at least {need95}",
    ):
        tune(FakeDesign(), TuneRequest(need95 - 1, 0, 0.05, confidence=0.95), runner=runner)
    with pytest.raises(ConfigError, match="confidence"):
        tune(FakeDesign(), TuneRequest(600, 0, 0.05, confidence=1.5), runner=runner)
    with pytest.raises(ConfigError, match="level"):
        tune(FakeDesign(), TuneRequest(600, 0, 0.05, level=0.5), runner=runner)
    with pytest.raises(ConfigError, match="far"):
        tune(FakeDesign(), TuneRequest(100, 0, 1.2), runner=runner)
    with pytest.raises(ConfigError, match="validate_seed"):
        tune(FakeDesign(), TuneRequest(600, 0, 0.05, validate_seed=0), runner=runner)
    assert calls == []


def test_tune_records_guarantee_and_verdict(tmp_path):
    d = FakeDesign()
    sc = {"horizon": 30.0, "eval_start": 2.0}
    avg = tune(d, TuneRequest(800, 0, 0.05, scenario=sc), runner=fake_runner)
    assert avg["confidence"] is None and avg["far_guarantee"] == "on average"
    conf = tune(d, TuneRequest(800, 0, 0.05, confidence=0.95, scenario=sc), runner=fake_runner)
    assert conf["confidence"] == 0.95 and conf["far_guarantee"] == "FAR <= 0.05 with 95 % confidence"
    assert conf["training"]["split"] == {"normalization_runs": 400, "calibration_runs": 400}
    for pay in (avg, conf):
        v = pay["validation"]
        assert v["verdict"] in dec.VERDICTS and v["passed"] == (v["verdict"] == "pass")
        assert (
            v["confidence_far_le_target"] == (v["upper"] <= 0.05) and v["n_min"] == 52
        )  # Wilson: z^2 (1 - t) / t
    assert conf["validation"]["far"] < avg["validation"]["far"]
    write_thresholds(tmp_path / "c.json", conf)
    back = load_thresholds(tmp_path / "c.json", d)
    assert back["confidence"] == 0.95 and back["validation"]["verdict"] == conf["validation"]["verdict"]


def test_load_thresholds_refuses_a_validation_without_verdict_and_reads_a_hand_written_file(tmp_path):
    # a validation block without the one-sided verdict: made by an older lpvjax, refused in one line
    old = {
        "thresholds": [1.0, 2.0, 3.0, 4.0],
        "persistence": 1,
        "far_target": 0.05,
        "correction": "joint",
        "validation": {"n": 400, "false_alarms": 4, "far": 0.01, "target": 0.05, "level": 0.95},
    }
    p = tmp_path / "old.json"
    p.write_text(json.dumps(old))
    with pytest.raises(ConfigError, match=r"^thresholds: .*old\.json was made by an older version of lpvjax"):
        load_thresholds(p, FakeDesign())
    # a hand-written file: thresholds alone, on target on average
    p.write_text(json.dumps({"thresholds": [1.0, 2.0, 3.0, 4.0], "far_target": 0.05}))
    d = load_thresholds(p, FakeDesign())
    assert d["confidence"] is None and d["far_guarantee"] == "on average"
    assert "validation" not in d and d["persistence"] == 1


def _cli_tune(monkeypatch, tmp_path, capsys, *extra, runner=fake_runner):
    """``lpvjax tune`` on the fake simulator: (rc, stdout, stderr, path)."""
    import importlib

    from lpvjax.cli.main import main

    # the module, not the function lpvjax.evaluate.decisions.tune that the package exports under the same name
    monkeypatch.setattr(
        importlib.import_module("lpvjax.design.resolve"), "load_design", lambda path: FakeDesign()
    )
    monkeypatch.setattr(importlib.import_module("lpvjax.evaluate.decisions.tune"), "simulate_point", runner)
    out = tmp_path / "th.json"
    rc = main(["tune", "--design", "unused", *extra, "--out", str(out)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err, out


def _quiet_validation(design, point, n, seed, thresholds, scenario):
    """The fake simulator, with 15 % smaller peaks on the held-out seed: the tuned thresholds are safe there."""
    r = fake_runner(design, point, n, seed, thresholds, scenario)
    if seed == 2:
        r.peaks.ppeak_pre[:] *= 0.85
        r.peaks.ppeak_post[:] *= 0.85
    return r


def _borderline_validation(design, point, n, seed, thresholds, scenario):
    """The fake simulator, with exactly 4.5 % of the held-out flights (seed 4) above the thresholds: on target
    on average, but not confirmed (the one-sided upper bound exceeds 5 %)."""
    r = fake_runner(design, point, n, seed, thresholds, scenario)
    if seed == 4:
        thr = np.asarray(thresholds, float)[:, 0]
        k = int(0.045 * n)
        for a in (r.peaks.ppeak_pre, r.peaks.ppeak_post):
            a[:] = 0.5 * thr
            a[:k] = 2.0 * thr
    return r


def test_cli_tune_always_writes_thresholds_with_verdict(monkeypatch, tmp_path, capsys):
    # "lpvjax tune --n 2000 --seed 1 --far 0.05" with held-out FAR well below the target (safe thresholds, the
    # target outside the two-sided interval) writes the file with verdict pass and exits 0
    args = ("--n", "2000", "--seed", "1", "--far", "0.05")
    rc, out, err, path = _cli_tune(monkeypatch, tmp_path, capsys, *args, runner=_quiet_validation)
    d = json.loads(path.read_text())
    v = d["validation"]
    assert rc == 0 and v["verdict"] == "pass" and not v["contains_target"] and v["upper"] <= 0.05
    assert d["far_guarantee"] == "on average" and d["confidence"] is None
    assert "verdict: PASS" in out and f"wrote {path}" in out
    rc, *_ = _cli_tune(monkeypatch, tmp_path, capsys, *args, "--strict", "--force", runner=_quiet_validation)
    assert rc == 0  # (the file exists: --force overwrites it)
    # an inconclusive held-out run: still written; --strict exits 2 with one line on stderr
    args = ("--n", "2000", "--seed", "3", "--far", "0.05", "--correction", "sidak")
    rc, out, err, path = _cli_tune(
        monkeypatch, tmp_path, capsys, *args, "--force", runner=_borderline_validation
    )
    v = json.loads(path.read_text())["validation"]
    assert rc == 0 and v["verdict"] == "inconclusive" and "verdict: INCONCLUSIVE" in out
    path.unlink()
    rc, out, err, path = _cli_tune(
        monkeypatch, tmp_path, capsys, *args, "--strict", runner=_borderline_validation
    )
    last = err.strip().splitlines()[-1]  # after the progress lines, one error line
    assert rc == 2 and path.exists() and last.startswith("lpvjax: error: --strict") and "inconclusive" in last


def test_cli_tune_strict_undersized_and_confidence(monkeypatch, tmp_path, capsys):
    # 40 held-out flights can never confirm FAR <= 0.05 (Wilson: n_for_zero_events(0.05, method="wilson") = 52)
    rc, out, err, path = _cli_tune(
        monkeypatch,
        tmp_path,
        capsys,
        "--n",
        "800",
        "--far",
        "0.05",
        "--validate-n",
        "40",
        "--strict",
        "--confidence",
        "0.95",
    )
    d = json.loads(path.read_text())
    assert rc == 2 and d["validation"]["verdict"] == "undersized" and "'undersized'" in err
    assert d["confidence"] == 0.95 and "95 % confidence" in out and "need >= 52" in out
    need95 = dec.required_runs(0.05, 4, "joint", confidence=0.95)
    rc, _, err, _ = _cli_tune(
        monkeypatch,
        tmp_path,
        capsys,
        "--n",
        str(need95 - 1),
        "--far",
        "0.05",
        "--confidence",
        "0.95",
        "--force",
    )
    assert rc == 2 and f"need at least {need95}" in err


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
@pytest.mark.slow
def test_tuned_far_holds_on_held_out_seeds_real_simulator(default_design):
    d = default_design
    sc = {"horizon": 15.0, "eval_start": 5.0}
    pay = tune(d, TuneRequest(400, 11, 0.05, correction="joint", validate_n=400, scenario=sc))
    v = pay["validation"]
    assert v["contains_target"], v
    assert v["alarm_array_false_alarms"] == v["false_alarms"]
    assert abs(pay["training"]["training_far"] - (math.floor(0.05 * 401) - 1) / 400) < 1e-12


# ---------------------------------------------------------------- CLI (real simulator, tiny flights)

CLI_SC = ["--horizon", "12", "--eval-start", "5"]
CLI_FAR, CLI_N = 0.1, 60  # >= required_runs(0.1, 4, "joint") = 49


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
        rc = main(
            [
                "tune",
                "--design",
                design_dir,
                "--n",
                str(CLI_N),
                "--seed",
                "3",
                "--far",
                str(CLI_FAR),
                *CLI_SC,
                "--out",
                str(path),
            ]
        )
    return rc, buf.getvalue(), path


@pytest.mark.slow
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
    assert v["n"] == CLI_N and v["seed"] == 4 and v["contains_target"] and v["verdict"] in dec.VERDICTS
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
        rc = main(
            [
                "tune",
                "--design",
                design_dir,
                "--n",
                str(need - 1),
                "--far",
                "0.05",
                "--correction",
                corr,
                *CLI_SC,
                "--out",
                str(out),
            ]
        )
        err = _err_line(capsys)
        assert rc == 2 and f"need at least {need}" in err and f"{need - 1} fault-free runs" in err, err
    a = 0.05 / p  # bonferroni: alpha = FAR / p; the smallest n with rank floor(a (n + 1)) >= 5
    assert math.floor(a * (need + 1)) >= 5 > math.floor(a * need)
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


@pytest.mark.slow
def test_cli_simulate_with_thresholds_adds_decisions(
    cli_thresholds, design_dir, default_design, tmp_path, capsys
):
    import pandas as pd

    from lpvjax.cli.main import main

    _, _, thr_path = cli_thresholds
    sc = tmp_path / "tiny.toml"
    sc.write_text(FAULT_TOML)
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--design",
            design_dir,
            "--scenario",
            str(sc),
            "--n",
            "12",
            "--seed",
            "5",
            "--thresholds",
            str(thr_path),
            "--no-progress",
            "--out",
            str(out),
        ]
    )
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
    rc = main(
        [
            "simulate",
            "--design",
            design_dir,
            "--scenario",
            "fault-free",
            "--n",
            "4",
            *CLI_SC,
            "--thresholds",
            str(bad),
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    err = _err_line(capsys)
    # one line naming the field and both counts (the shared reader checks the file before running)
    assert (
        rc == 2 and "thresholds" in err and f"has {p - 1} thresholds" in err and f"has {p} residuals" in err
    ), err
    assert not (out / "realizations.parquet").exists()
    # the sweep and tune-file readers refuse it the same way
    rc = main(
        [
            "sweep",
            "--design",
            design_dir,
            "--thresholds",
            str(bad),
            "--no-progress",
            "--out",
            str(tmp_path / "sw"),
        ]
    )
    err = _err_line(capsys)
    assert rc == 2 and f"{p - 1} thresholds but the design has {p} residuals" in err


def test_tune_scenario_flies_the_scenarios_conditions_and_records_them(tmp_path, monkeypatch, capsys):
    # `tune --scenario paper-faulty` flies that scenario's x_hat(0) and set points (faults removed), not
    # hover, and the file records what it was tuned on
    import lpvjax.evaluate.decisions.tune as tmod
    from lpvjax.cli.main import main
    from lpvjax.evaluate.decisions.tuned_on import scenario_mismatch

    seen = {}

    def fake_tune(design, request, **k):
        scenario, scenario_name = request.scenario, request.scenario_name
        seen.update(scenario=scenario, name=scenario_name)
        return {
            "thresholds": [1.0],
            "correction": "joint",
            "persistence": 1,
            "far_guarantee": "",
            "scenario": scenario,
            "scenario_name": scenario_name,
        }

    monkeypatch.setattr(tmod, "tune", fake_tune)
    monkeypatch.setattr("lpvjax.design.resolve.resolve_design", lambda *a, **k: FakeDesign())
    out = tmp_path / "thr.json"
    rc = main(
        [
            "tune",
            "--n",
            "100",
            "--far",
            "0.05",
            "--scenario",
            "paper-faulty",
            "--eval-start",
            "5",
            "--validate-n",
            "0",
            "-q",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    assert seen["name"] == "paper-faulty" and seen["scenario"]["estimate_init"] == "fixed"
    assert (
        "reference" in seen["scenario"]
        and "faults" not in seen["scenario"]
        and seen["scenario"]["eval_start"] == 5
    )
    d = json.loads(out.read_text())
    assert d["scenario_name"] == "paper-faulty"
    assert scenario_mismatch(d, "paper-faulty") is None and scenario_mismatch(d, "paper-fault-free") is None
    assert "tuned on scenario 'paper-faulty'" in scenario_mismatch(d, "fault-free")
    # a file tuned on hover (or that does not record its scenario) is flagged when paper-faulty is flown
    assert "estimate_init" in scenario_mismatch({"scenario": {"horizon": 40.0}}, "paper-faulty")


def test_decision_counts_warn_when_the_faulty_flights_are_pre_alarmed():
    # 1000 of 1000 flights pre-alarmed: the decision counts say so and warn, beside the status counts
    import pandas as pd

    from lpvjax.evaluate.decisions.tuned_on import decision_counts, decision_lines

    n = 100
    t = pd.DataFrame(
        {
            "status": ["ok"] * n,
            "fault_sensor": [2] * n,
            "pre_alarmed": [True] * 98 + [False] * 2,
            "detected": [False] * 98 + [True] * 2,
            "isolated": [-3] * 98 + [2, 1],
            "false_alarm": [True] * 98 + [False] * 2,
        }
    )
    c = decision_counts(t)
    assert (c["pre_alarmed"], c["evaluable"], c["detected"], c["isolated"]) == (98, 2, 2, 1)
    line, warn = decision_lines(c)
    assert "98 pre-alarmed" in line and "2 detected, 1 correctly isolated" in line
    assert (
        warn.startswith("warning: 98/100 = 98 % of the faulty flights are pre-alarmed") and "\n" not in warn
    )
    assert decision_lines(decision_counts(t.assign(pre_alarmed=False)))[1] is None


def test_tune_keeps_the_startup_warning_for_the_report():
    # the simulator's start-up warning is kept in the thresholds file for report.md, not only printed
    from types import SimpleNamespace

    from lpvjax.evaluate.report.text import _thresholds_section

    def runner(*a, **k):
        res = fake_runner(*a, **k)
        res.meta = dict(getattr(res, "meta", {}) or {}) | {"startup_warning": "peaks cluster at the start"}
        return res

    pay = tune(
        FakeDesign(), TuneRequest(600, 0, 0.05, scenario={"horizon": 30.0, "eval_start": 2.0}), runner=runner
    )
    assert pay["startup_warning"] == "peaks cluster at the start"
    run = SimpleNamespace(thresholds={"A|p1": pay}, spec=SimpleNamespace())
    md = "\n".join(_thresholds_section(run, ["x", "y", "z", "psi"][: len(pay["thresholds"])]))
    assert "**start-up warning** of its tuning flights: peaks cluster at the start" in md


def test_thresholds_view_types_the_payload_and_names_who_needs_the_onset_statistics(tmp_path):
    old = tmp_path / "old.json"
    old.write_text('{"thresholds": [0.5, 0.6], "persistence": 2}')  # no detector, no onset statistics
    th = Thresholds.of(load_thresholds(old))
    assert th.values.tolist() == [0.5, 0.6] and th.persistence == 2 and th.detector == "gos"
    assert th.onset_noise is None and th.payload["thresholds"] is th.values
    with pytest.raises(ConfigError, match=r"^who needs the fault-free onset statistics .*: do this$"):
        th.require_onset_noise("who", "do this")
    new = tmp_path / "new.json"
    new.write_text(
        '{"thresholds": [0.5], "detector": "cusum", "onset_noise": {"mean": [0.1], "std": [0.02], "split_at": 5}}'
    )
    th = Thresholds.of(load_thresholds(new))
    assert th.detector == "cusum" and th.persistence == 1
    assert th.require_onset_noise("who", "fix") == ([0.1], [0.02])
    half = tmp_path / "half.json"
    half.write_text('{"thresholds": [0.5], "onset_noise": {"mean": [0.1], "std": null}}')
    assert Thresholds.of(load_thresholds(half)).onset_noise is None
