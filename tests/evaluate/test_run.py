"""Sweep spec validation, resume after interrupt, stale-point protection (fake simulator)."""

import dataclasses
import json
import tomllib

import numpy as np
import pandas as pd
import pytest
from fakesim import (
    SPEC,  # noqa: E402  (shared with the compare tests)
    FakeDesign,
    fake_runner,
)

import lpvjax.evaluate as sweep
from lpvjax.errors import ConfigError
from lpvjax.sim.faults import fault_targets


def _spec(text=SPEC, **over):
    return sweep.parse_spec(tomllib.loads(text), text, "spec.toml")


@pytest.mark.parametrize(
    "text,match",
    [
        (SPEC.replace("seed = 3", "seed = 3\nbogus = 1"), r"spec.toml:5: \[sweep\] bogus: unknown key"),
        (SPEC.replace("n = 40\n", 'n = "forty"\n'), r"spec.toml:3: \[sweep\] n: must be an integer"),
        (
            SPEC.replace("magnitude = [0.1, 0.3, 1.0]", "magnitude = []"),
            r"spec.toml:\d+: \[grid\] magnitude: empty grid",
        ),
        (
            SPEC.replace("far = 0.05", "far = 1.5"),
            r"\[thresholds\] far: false-alarm target must be in \(0, 1\)",
        ),
        (SPEC + "\n[extra]\nx = 1\n", r"spec.toml:\d+: unknown table or key 'extra'"),
        (SPEC.replace("onset = [10.0]", "onset = [50.0]"), r"\[grid\] onset: onset 50.0 s is outside"),
        (
            SPEC.replace('sensor = ["x", 2]', 'sensor = ["x", 2.5]'),
            r"\[grid\] sensor: must be a list of sensor names",
        ),
        (SPEC.replace("magnitude = [0.1, 0.3, 1.0]\n", ""), r"\[grid\] magnitude: missing"),
    ],
)
def test_spec_errors_name_key_and_line(text, match):
    with pytest.raises(ConfigError, match=match):
        _spec(text)


def test_spec_confidence_passes_through_to_tuning(tmp_path):
    from lpvjax.evaluate.run import _thresholds_for

    assert _spec().confidence is None
    with pytest.raises(ConfigError, match=r"\[thresholds\] confidence: must be in \(0, 1\)"):
        _spec(SPEC.replace("far = 0.05", "far = 0.05\nconfidence = 1.5"))
    with pytest.raises(ConfigError, match=r"\[thresholds\] confidence: must be a number"):
        _spec(SPEC.replace("far = 0.05", 'far = 0.05\nconfidence = "high"'))
    with pytest.raises(ConfigError, match=r"confidence: applies to tuning"):
        _spec(SPEC.replace("far = 0.05", 'file = "t.json"\nconfidence = 0.95'))
    spec = _spec(SPEC.replace("far = 0.05\ntune_n = 400", "far = 0.05\nconfidence = 0.95\ntune_n = 800"))
    assert spec.confidence == 0.95
    d = FakeDesign()
    th = _thresholds_for(spec, d, "A", 1, tmp_path, fake_runner, spec.scenario).payload
    assert th["confidence"] == 0.95 and th["far_guarantee"] == "FAR <= 0.05 with 95 % confidence"
    assert th["validation"]["verdict"] in sweep.VERDICTS
    s0 = _spec().with_overrides(dtype="float64")  # another precision: another cached thresholds file
    plain = _thresholds_for(s0, d, "A", 1, tmp_path, fake_runner, s0.scenario).payload
    assert plain["confidence"] is None and plain["far_guarantee"] == "on average"
    # the cached thresholds file is named by the hash of every input of the tuning
    from lpvjax.io import config_hash

    cfg = {
        "far": s0.far,
        "correction": s0.correction,
        "n": s0.tune_n,
        "seed": s0.seed + 1_000_003,
        "persistence": 1,
        "validate_n": s0.validate_n,
        "scenario": s0.scenario,
        "design": d.hash,
        "confidence": None,
        "dtype": "float64",
        "detector": "gos",
        "calibration": None,
    }
    assert (tmp_path / "thresholds" / f"{config_hash(cfg)}.json").exists()
    assert len(list((tmp_path / "thresholds").glob("*.json"))) == 2


def test_spec_files_in_repo_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]  # the repository (tests/evaluate/ is two levels down)
    files = sorted((root / "sweeps").glob("*.toml"))
    assert files
    for f in files:
        s = sweep.load_spec(f)
        assert s.grid["magnitude"], f
        if s.threshold_file is None and s.tune_n is not None:  # the spec's tuning run is large enough
            assert s.tune_n >= sweep.required_runs(s.far, 4, s.correction, confidence=s.confidence), f
    d = sweep.default_spec()
    assert d.n >= 64 and d.tune_n >= sweep.required_runs(d.far, 4, d.correction)


def test_expand_adds_fault_free_counterparts():
    s = _spec(SPEC.replace("onset = [10.0]", "onset = [10.0]\npersistence = [1, 3]"))
    pts = sweep.expand(s, ["x", "y", "z", "psi"], ["A"])
    faulty = [p for p in pts if p.fault_sensor >= 0]
    free = [p for p in pts if p.fault_sensor < 0]
    assert len(faulty) == 3 * 2 * 2 and len(free) == 2
    assert {p.fault_sensor for p in faulty} == {0, 2}


def test_the_grid_names_imu_channels_after_the_sensors_only_for_a_design_that_reads_the_imu():
    s = _spec(SPEC.replace('sensor = ["x", 2]', 'sensor = ["x", "imu.gz"]'))
    sensors = ["x", "y", "z", "psi"]
    pts = sweep.expand(s, sensors, ["A"], fault_targets(sensors, reads_imu=True))
    assert {p.fault_sensor for p in pts if p.fault_sensor >= 0} == {0, 9}
    with pytest.raises(ConfigError, match=r"\[grid\] sensor: 'imu.gz' is an IMU channel"):
        sweep.expand(s, sensors, ["A"])


def _run(tmp, spec, runner=fake_runner, **kw):
    return sweep.run_sweep(spec, tmp, runner=runner, designs={"A": FakeDesign()}, **kw)


@pytest.mark.slow
def test_sweep_outputs_and_resume_after_interrupt(tmp_path):
    spec = _spec()
    full = _run(tmp_path / "full", spec)
    n_points = full.ran
    assert n_points == 3 * 2 + 1 and full.skipped == 0
    for f in (
        "results.parquet",
        "summary.csv",
        "report.md",
        "figures/detection_bias.png",
        "figures/roc_bias.png",
        "figures/far_calibration.png",
        "figures/delay_vs_magnitude_bias.png",  # three magnitudes: the median delay against them
    ):
        assert (tmp_path / "full" / f).exists(), f
    res = pd.read_parquet(tmp_path / "full" / "results.parquet")
    assert {"metric", "value", "lo", "hi", "point_hash"} <= set(res.columns)
    dr = res[res.metric == "detection_rate"]
    assert (dr["lo"] <= dr["value"]).all() and (dr["value"] <= dr["hi"]).all()
    # larger faults are detected more often (fake: shift grows with |m|)
    x = dr[dr.fault_sensor == 0].sort_values("magnitude")["value"].to_numpy()
    assert x[-1] == 1.0 and x[0] < x[-1]
    report = (tmp_path / "full" / "report.md").read_text()
    assert "observer γ = 0.5" in report and "figures/detection_bias.png" in report
    assert report.index("figures/delay_bias.png") < report.index("figures/delay_vs_magnitude_bias.png")
    # the causal decision is the primary one; the onset-anchored one a labelled oracle column
    iso_head = [
        ln
        for ln in report.splitlines()
        if ln.startswith("| sensor | magnitude | detected | correct (from the first alarm) |")
    ]
    assert iso_head and all("onset-anchored (reads the true onset; not a bound)" in ln for ln in iso_head)
    assert "0.1 s from the first alarm" in report
    summary = pd.read_csv(tmp_path / "full" / "summary.csv")
    assert {"isolation_accuracy", "isolation_accuracy_directional_oracle"} <= set(summary.columns)
    # the tracking section: a row per faulty cell with each output's post-onset RMSE and its interval
    m = full.metrics
    tx = m[(m.metric == "track_x_rmse") & (m.fault_sensor == 0) & (m.magnitude == 1.0)].iloc[0]
    track = report.split("## Tracking\n", 1)[1].split("\n## ", 1)[0]
    row = next(ln for ln in track.splitlines() if ln.startswith("| x | 1 m |"))
    assert f"| {tx['value']:.3g} [{tx['lo']:.3g}, {tx['hi']:.3g}] |" in row

    # interrupt after 3 simulated points (calls 1-2 tune and validate); finished points stay on disk
    calls = []

    def flaky(*a, **k):
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(1)
        return fake_runner(*a, **k)

    out = tmp_path / "resumed"
    with pytest.raises(KeyboardInterrupt):
        _run(out, spec, runner=flaky)
    assert len(list((out / "points").glob("*.parquet"))) == 3
    assert not (out / "report.md").exists()
    again = _run(out, spec)
    assert (again.ran, again.skipped) == (n_points - 3, 3)
    a = again.metrics.sort_values(sweep.CELL_KEYS + ["metric"]).reset_index(drop=True)
    b = full.metrics.sort_values(sweep.CELL_KEYS + ["metric"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    third = _run(out, spec)
    assert third.ran == 0


@pytest.mark.slow
def test_changed_spec_does_not_reuse_stale_points(tmp_path):
    _run(tmp_path, _spec())
    changed = _run(tmp_path, _spec(SPEC.replace("n = 40", "n = 41")), report=False)
    assert changed.skipped == 0 and changed.ran == 7
    assert (changed.decided.groupby("point_hash").size() == 41).all()


@pytest.mark.slow
def test_failing_run_keeps_previous_outputs(tmp_path):
    _run(tmp_path, _spec())
    before = (tmp_path / "report.md").read_bytes()

    def broken(design, point, *a, **k):
        if point.magnitude == 1.0:
            raise ConfigError("simulator: boom")
        return fake_runner(design, point, *a, **k)

    with pytest.raises(ConfigError):
        _run(tmp_path, _spec(SPEC.replace("seed = 3", "seed = 4")), runner=broken)
    assert (tmp_path / "report.md").read_bytes() == before


def test_cli_bad_spec_one_line_exit_2(tmp_path, capsys):
    from lpvjax.cli.main import main

    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC.replace("[grid]", "[grid]\nmagnitudes = [1.0]"))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.toml:16: [grid] magnitudes: unknown key" in err
    assert not (tmp_path / "o").exists()


# ------------------------------------------- real simulator: interrupt, resume, failing run (CLI level)

REAL_SPEC = """\
[sweep]
name = "real"
n = 8
seed = 7

[thresholds]
file = "{thr}"

[scenario]
horizon = 12.0
eval_start = 5.0

[grid]
magnitude = [0.5, 1.0]
sensor = ["y"]
onset = [8.0]
"""


def _real_spec(tmp_path, default_design):
    import json

    p = default_design.arrays["incidence"].shape[0]
    thr = tmp_path / "thr.json"
    thr.write_text(
        json.dumps(
            {
                "thresholds": [0.9] * p,
                "persistence": 1,  # inputs, not expected outputs
                "onset_noise": {"mean": [0.1] * p, "std": [0.05] * p},
            }
        )
    )
    spec = tmp_path / "real.toml"
    spec.write_text(REAL_SPEC.format(thr=thr))
    return spec


def _interrupt_after(monkeypatch, n_ok, exc):
    """Let the real simulator run ``n_ok`` points, then raise ``exc`` (as Ctrl-C / a crash would)."""
    from lpvjax.evaluate.decisions import points as mc

    calls = []

    def runner(*a, **k):
        if len(calls) >= n_ok:
            raise exc
        calls.append(a[1])
        return mc.simulate_point(*a, **k)

    from lpvjax.evaluate import run as sweep_module

    monkeypatch.setattr(sweep_module, "simulate_point", runner)
    return calls


@pytest.mark.slow
def test_real_sweep_interrupt_resume_matches_uninterrupted(
    tmp_path, monkeypatch, capsys, design_dir, default_design
):
    from lpvjax.cli.main import main

    spec = _real_spec(tmp_path, default_design)
    args = ["sweep", str(spec), "--design", design_dir, "--no-progress"]
    full = tmp_path / "full"
    assert main(args + ["--out", str(full)]) == 0
    total = len(list((full / "points").glob("*.parquet")))
    assert total == 3  # two magnitudes on y + the fault-free counterpart
    import re
    from pathlib import Path

    said = capsys.readouterr().out
    report = (full / "report.md").read_text()
    # one wall time: the CLI prints the report's
    wall = re.search(r"wall time (\d+) s", said).group(1)
    assert f"wall time {wall} s" in report
    # the design actually used, with its path and full hash
    assert str(Path(design_dir).resolve()) in report and default_design.hash in report

    out = tmp_path / "resumed"
    calls = _interrupt_after(monkeypatch, 1, KeyboardInterrupt())
    assert main(args + ["--out", str(out)]) == 130
    assert "re-run to resume" in capsys.readouterr().err
    assert len(calls) == 1
    done = list((out / "points").glob("*.parquet"))
    assert len(done) == 1  # the finished point, nothing half-written
    assert [f.name for f in (out / "points").iterdir()] == [done[0].name]  # no temporary leftovers
    assert not (out / "results.parquet").exists() and not (out / "report.md").exists()
    kept = done[0].read_bytes()
    # the finished point is intact: identical to the same point of the uninterrupted run
    timing = ["realizations_per_s"]  # wall-clock speed, the only non-deterministic column
    pd.testing.assert_frame_equal(
        pd.read_parquet(done[0]).drop(columns=timing),
        pd.read_parquet(full / "points" / done[0].name).drop(columns=timing),
    )

    monkeypatch.undo()
    assert main(args + ["--out", str(out)]) == 0
    assert f"{total - 1} points simulated, 1 reused" in capsys.readouterr().out
    assert done[0].read_bytes() == kept  # skipped, not recomputed
    a = pd.read_parquet(out / "results.parquet")
    b = pd.read_parquet(full / "results.parquet")
    keys = sweep.CELL_KEYS + ["metric"]
    pd.testing.assert_frame_equal(
        a.sort_values(keys).reset_index(drop=True), b.sort_values(keys).reset_index(drop=True)
    )
    det = a[(a.metric == "detection_rate") & (a.fault_sensor == 1)].sort_values("magnitude")
    assert len(det) == 2 and (det["n"] > 0).all()
    # the fault-free twin is split at the faulty points' onset: its post window [onset, T] is the ROC negatives'
    pts = pd.concat([pd.read_parquet(f) for f in (full / "points").glob("*.parquet")], ignore_index=True)
    twin, faulty = pts[pts.fault_sensor < 0], pts[pts.fault_sensor >= 0]
    assert len(twin) and set(twin["onset"]) == set(faulty["onset"]) and np.isfinite(twin["onset"]).all()
    assert (twin["fault_type"] == "none").all() and (twin["magnitude"] == 0).all()
    assert twin["r0_ppeak_post"].notna().all() and np.isfinite(twin["score_post"]).all()
    assert (twin["false_alarm"] == twin[[c for c in twin if c.startswith("fa_c")][0]]).all()
    auc = a[(a.metric == "auc")]
    assert len(auc) == 2 and auc["value"].notna().all()


@pytest.mark.slow
def test_real_sweep_failing_run_keeps_previous_outputs(
    tmp_path, monkeypatch, capsys, design_dir, default_design
):
    from lpvjax.cli.main import main
    from lpvjax.errors import SimulationError

    spec = _real_spec(tmp_path, default_design)
    out = tmp_path / "o"
    args = ["sweep", str(spec), "--design", design_dir, "--no-progress", "--out", str(out)]
    assert main(args) == 0
    files = ("results.parquet", "report.md", "summary.csv", "mdf.csv", "figures/detection_bias.png")
    before = {f: (out / f).read_bytes() for f in files}
    capsys.readouterr()
    # a changed run (--n 9: every point recomputed) that fails at its second point
    _interrupt_after(monkeypatch, 1, SimulationError("simulator: boom"))
    assert main(args + ["--n", "9", "--force"]) == 2  # another run into a finished folder: --force
    assert capsys.readouterr().err.strip() == "lpvjax: error: simulator: boom"
    assert {f: (out / f).read_bytes() for f in files} == before
    # ... and a Ctrl-C in the middle of another changed run leaves them untouched as well
    _interrupt_after(monkeypatch, 0, KeyboardInterrupt())
    assert main(args + ["--n", "10", "--force"]) == 130
    assert {f: (out / f).read_bytes() for f in files} == before


def test_directional_rule_without_onset_statistics_is_a_clear_error(tmp_path):
    thr = tmp_path / "thr.json"
    thr.write_text('{"thresholds": [0.9, 0.9, 0.9, 0.9], "persistence": 1}')  # an old file: no onset_noise
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("far = 0.05\ntune_n = 400\nvalidate_n = 400", f'file = "{thr}"'))
    called = []
    with pytest.raises(ConfigError, match="'directional' needs the fault-free onset statistics"):
        sweep.run_sweep(
            sweep.load_spec(spec),
            tmp_path / "o",
            runner=lambda *a, **k: called.append(1),
            designs={"default": FakeDesign()},
            report=False,
        )
    assert not called  # refused before simulating
    spec.write_text(
        SPEC.replace("far = 0.05\ntune_n = 400\nvalidate_n = 400", f'file = "{thr}"').replace(
            "seed = 3", 'seed = 3\nrules = ["earliest", "window"]'
        )
    )
    run = sweep.run_sweep(
        sweep.load_spec(spec),
        tmp_path / "o2",
        runner=fake_runner,
        designs={"default": FakeDesign()},
        report=False,
    )
    assert "isolated_window" in run.decided.columns and "isolated_earliest" not in run.decided.columns


@pytest.mark.slow
def test_loop_variants_get_their_own_scenario_and_thresholds(tmp_path):
    text = SPEC.replace(
        "[grid]",
        '[variants]\nmeasured-yaw = { input_rotation = "measured" }\n'
        'late = { eval_start = 5.0, disturbance = { on = "sensors" } }\n\n[grid]\n'
        'variant = ["default", "measured-yaw", "late"]',
    )
    spec = _spec(text)
    assert spec.variant_scenario("late") == spec.scenario | {
        "eval_start": 5.0,
        "disturbance": {"on": "sensors"},
    }
    seen = []

    def runner(design, point, n, seed, thresholds, scenario):
        seen.append((point.variant, scenario.get("input_rotation"), scenario.get("eval_start")))
        return fake_runner(design, point, n, seed, thresholds, scenario)

    run = sweep.run_sweep(
        spec, tmp_path / "o", runner=runner, designs={"default": FakeDesign()}, report=False
    )
    assert {v for v, *_ in seen} == {"default", "measured-yaw", "late"}
    assert ("measured-yaw", "measured", 2.0) in seen and ("late", None, 5.0) in seen
    assert set(run.decided["variant"]) == {"default", "measured-yaw", "late"} and len(run.thresholds) == 3
    for bad, match in (
        ("[variants]\nx = { bogus = 1 }\n", "unknown scenario key 'bogus'"),
        ('[variants]\ndefault = { input_rotation = "true" }\n', "not named 'default'"),
    ):
        with pytest.raises(ConfigError, match=match):
            _spec(SPEC.replace("[grid]", bad + "\n[grid]"))
    with pytest.raises(ConfigError, match="variant 'nope' is not defined"):
        _spec(SPEC.replace("[grid]", '[grid]\nvariant = ["nope"]'))


# ------------------------------------------------------------------ the report hides nothing (fake simulator)

REPORT_SPEC = SPEC.replace("magnitude = [0.1, 0.3, 1.0]", "magnitude = [-0.5, 0.5, 1.0]").replace(
    'sensor = ["x", 2]', 'sensor = ["x", "psi"]'
)


def _report_runner(design, point, n, seed, thresholds, scenario):
    """Fake flights where the sign matters, x faults look like y faults, and psi at 1.0 mostly diverges."""
    gain = 6.0 if point.magnitude > 0 else 1.5
    swapped = point.fault_sensor == 0
    if swapped:  # every residual but r¬y responds: the signature of a y fault
        point = dataclasses.replace(point, fault_sensor=1)
    res = fake_runner(design, point, n, seed, thresholds, scenario, gain=gain)
    if swapped:
        res.table["fault_sensor"] = 0
    if point.fault_sensor == 3 and point.magnitude == 1.0:
        res.table.loc[res.table.index[2:], "status"] = "diverged"  # 38 of 40 flights lose control
    return res


@pytest.mark.slow
def test_report_shows_divergence_signs_units_and_adds_up(tmp_path):
    run = _run(tmp_path, _spec(REPORT_SPEC), runner=_report_runner)
    text = (tmp_path / "report.md").read_text()
    rows = {
        ln.split("|")[1].strip() + " " + ln.split("|")[2].strip(): ln
        for ln in text.splitlines()
        if ln.startswith("| x |") or ln.startswith("| psi |")
    }
    # signed magnitudes stay apart, with their units (m for x, rad for psi)
    assert "x -0.5 m" in rows and "x 0.5 m" in rows and "psi -0.5 rad" in rows and "psi 0.5 rad" in rows
    m = run.metrics
    dr = m[(m.metric == "detection_rate") & (m.fault_sensor == 3)].set_index("magnitude")["value"]
    assert dr[-0.5] < dr[0.5]
    # 2 valid flights of 40 are not a rate: n/a, the diverged share instead, and no MDF rests on the cell
    det_row = [ln for ln in text.splitlines() if ln.startswith("| psi | 1 rad |")][0]
    assert "n/a (2 evaluable)" in det_row and "38 = 95.0 %" in det_row and "100.0 %" not in det_row
    mdf = pd.read_csv(tmp_path / "mdf.csv")
    psi_pos = mdf[(mdf.sensor == "psi") & (mdf.sign == 1)].iloc[0]
    assert "1 (2 evaluable)" in psi_pos["excluded"] and psi_pos["cells_used"] == 1
    summary = pd.read_csv(tmp_path / "summary.csv")
    lost = summary[(summary.fault_sensor == 3) & (summary.magnitude == 1.0)].iloc[0]
    assert not lost["enough_valid"] and np.isnan(lost["detection_rate"]) and lost["diverged_rate"] == 0.95
    # the tidy outputs name the sensors (x, y, z, psi, none), next to the code
    assert lost["sensor"] == "psi" and set(summary["sensor"]) <= {"x", "y", "z", "psi", "none"}
    assert (summary.loc[summary.fault_sensor < 0, "sensor"] == "none").all()
    res = pd.read_parquet(tmp_path / "results.parquet")
    assert list(res.columns).index("sensor") == list(res.columns).index("fault_sensor") + 1
    assert set(res.loc[res.fault_sensor == 0, "sensor"]) == {"x"}
    conf = pd.read_csv(tmp_path / "confusion.csv")
    assert {"true_sensor", "decided_as"} <= set(conf.columns) and "none" in set(conf["decided_as"])
    # the claim verdicts add up to the cells, the diverged cell included
    claims = pd.read_csv(tmp_path / "claims.csv")
    assert len(claims) == len(m[m.metric == "n_total"]) == 7
    assert claims.set_index(["fault_sensor", "magnitude"]).loc[(3, 1.0), "verdict"] == "too few valid flights"
    assert "7 cells: " in text
    # mis-isolations have their own column and the systematic x -> y swap is spelled out
    assert "| mis-isolated |" in text and "Systematic mis-isolations" in text and "as **y**" in text
    # false alarms per flight-hour with an interval, labelled as flights (not alarm events)
    assert "flights with a false alarm per flight-hour" in text
    fa_row = [ln for ln in text.splitlines() if " h |" in ln][0]
    assert "[" in fa_row
    # residuals named by the sensor they exclude; the design named with its hash
    assert "r¬x" in text and "r0" not in text and "fake-design-A" in text


@pytest.mark.slow
def test_one_wall_time(tmp_path, monkeypatch):
    import time

    from lpvjax.evaluate import run as sweep_module

    seen = []
    real = sweep_module.write_sweep_outputs

    def slow(run, sensors, *args):
        seen.append(run.wall_seconds)
        time.sleep(1.1)  # writing the report takes time: it must not change the stated wall time
        return real(run, sensors, *args)

    monkeypatch.setattr(sweep_module, "write_sweep_outputs", slow)
    r = _run(tmp_path, _spec())
    assert r.wall_seconds == seen[0]
    assert f"wall time {r.wall_seconds:.0f} s" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_report_says_the_startup_warning_of_the_tuning_flights(tmp_path):
    # the start-up warning of the tuning flights reaches report.md, not only the terminal
    def runner(design, point, *a, **k):
        res = fake_runner(design, point, *a, **k)
        if point.fault_sensor < 0:
            res.meta["startup_warning"] = "fault-free residual peaks cluster at the start (fake)"
        return res

    _run(tmp_path, _spec(), runner=runner)
    text = (tmp_path / "report.md").read_text()
    assert (
        "**start-up warning** of its tuning flights: fault-free residual peaks cluster at the start (fake)"
        in text
    )
    assert "**start-up transient** in the tuning flights (section Thresholds)" in text


@pytest.mark.slow
def test_sweep_dtype_reaches_every_simulation_and_is_recorded(tmp_path, monkeypatch):
    """float32 is the sweeps' default and reaches the real runner; ``--dtype float64`` reaches a custom runner too;
    manifest.json records the precision, whose points and thresholds are files of their own; the spec's config
    records the precision either way."""
    import json

    import lpvjax.evaluate.run as run_mod

    base = _spec()
    assert base.dtype == "float32" and base.config()["dtype"] == "float32"
    f64 = base.with_overrides(dtype="float64")
    assert f64.config()["dtype"] == "float64" and f64.config_hash() != base.config_hash()
    with pytest.raises(ConfigError, match="--dtype must be float64 or float32"):
        base.with_overrides(dtype="float16")
    seen = []

    def runner(*a, dtype="unset", **k):
        seen.append(dtype)
        return fake_runner(*a, **k)

    monkeypatch.setattr(run_mod, "simulate_point", runner)  # the real runner's place: always told the dtype
    out = {}
    for spec, name, given in ((base, "f32", None), (f64, "f64", runner), (base, "f32-custom", runner)):
        seen.clear()
        sweep.run_sweep(
            spec,
            tmp_path / name,
            runner=given,
            designs={"A": FakeDesign()},
        )
        out[name] = (
            set(seen),
            json.loads((tmp_path / name / "manifest.json").read_text())["dtype"],
            {p.name for p in (tmp_path / name / "points").iterdir()},
            {p.name for p in (tmp_path / name / "thresholds").iterdir()},
        )
    assert out["f32"][:2] == ({"float32"}, "float32") and out["f64"][:2] == ({"float64"}, "float64")
    assert out["f32-custom"][:2] == ({"unset"}, "float32")  # a custom runner is told only a non-default dtype
    assert (
        "simulated in float32 (`--dtype float64` for the reference"
        in (tmp_path / "f32" / "report.md").read_text()
    )
    assert "simulated in float64." in (tmp_path / "f64" / "report.md").read_text()
    assert not out["f64"][2] & out["f32"][2] and not out["f64"][3] & out["f32"][3]


def test_point_table_isolates_at_the_first_alarm_and_keeps_the_onset_anchored_oracle():
    """The primary ``isolated`` (and so ``isolation_accuracy``) is the directional rule on the
    window after the first alarm; the true-onset window is the labelled oracle column, over the same flights."""
    from lpvjax.evaluate.decisions.isolation import ORACLE_COLUMN, ORACLE_METRIC, decide
    from lpvjax.evaluate.decisions.metrics import cell_metrics
    from lpvjax.evaluate.decisions.points import Point
    from lpvjax.evaluate.decisions.rules import fault_directions
    from lpvjax.evaluate.sweep.groups import point_table as _point_table

    spec, d = _spec(), FakeDesign()
    thr = np.tile([[3.0, 6.0]], (4, 1))
    res = fake_runner(d, Point(fault_sensor=1, magnitude=0.8, onset=10.0), 200, 7, thr, spec.scenario)
    ri = {"directions": fault_directions(d), "noise": (np.full(4, 1.0), np.full(4, 1.0))}
    tab = _point_table(res, Point(fault_sensor=1, magnitude=0.8, onset=10.0), d, thr, spec, "h", ri)
    kw = {"incidence": d.incidence, "window": spec.window, "rule": "directional", **ri}
    np.testing.assert_array_equal(tab["isolated"], decide(res, 0, **kw)["isolated"])
    np.testing.assert_array_equal(tab[ORACLE_COLUMN], decide(res, 0, anchor="onset", **kw)["isolated"])
    det = tab["detected"].to_numpy(bool)
    assert det.sum() > 20 and (tab["isolated"][det] != tab[ORACLE_COLUMN][det]).any()
    m = cell_metrics(tab, tracked=[]).set_index("metric")
    truth = 1
    for metric, col in (("isolation_accuracy", "isolated"), (ORACLE_METRIC, ORACLE_COLUMN)):
        assert m.loc[metric, "count"] == int((det & (tab[col] == truth)).sum())
        assert (
            m.loc[metric, "n"] == det.sum()
        )  # the same detected (evaluable: valid, not pre-alarmed) flights
    assert m.loc["isolation_accuracy", "value"] != m.loc[ORACLE_METRIC, "value"]


@pytest.mark.slow
def test_fault_free_n_flies_more_fault_free_flights_and_enters_the_hash(tmp_path):
    """``[sweep] fault_free_n``: the fault-free points get that many flights (their first ``n`` the faulty
    points' flights), the others ``n``; it is part of the spec's hash; outside 1 .. 2**32 a one-line error."""
    base = _spec()
    assert base.config()["fault_free_n"] is None
    more = _spec(SPEC.replace("[sweep]\n", "[sweep]\nfault_free_n = 700\n", 1))
    assert more.fault_free_n == 700 and more.config_hash() != base.config_hash()
    with pytest.raises(ConfigError, match=r"\[sweep\] fault_free_n: must be an integer in 1 \.\. 2\*\*32"):
        _spec(SPEC.replace("[sweep]\n", "[sweep]\nfault_free_n = 0\n", 1))
    seen = {}

    def runner(design, point, n, *a, **k):
        seen.setdefault(point.fault_sensor < 0, set()).add(n)
        return fake_runner(design, point, n, *a, **k)

    sweep.run_sweep(more, tmp_path / "o", runner=runner, designs={"A": FakeDesign()})
    assert seen[False] == {more.n} and 700 in seen[True]
    res = pd.read_parquet(tmp_path / "o" / "results.parquet")
    fa = res[(res["metric"] == "false_alarm_rate") & (res["sensor"] == "none")]
    assert (fa["n"] == 700).all() and len(fa)


@pytest.mark.slow
def test_report_records_a_design_folder_relative_to_the_output_folder(tmp_path):
    """The report and its manifest name a design folder relative to the results (moved together, they stay
    true) and beside it the design's hash; an absolute path would name this machine's folders."""
    import json

    from design_stub import stub_design

    import lpvjax.evaluate.run as run_mod

    design = stub_design()
    design.save(tmp_path / "designs" / "mine")
    out = tmp_path / "results"
    assert run_mod.relative_origin(str((tmp_path / "d").resolve()) + " (cached)", out) == "../d (cached)"
    assert run_mod.relative_origin("given (in memory)", out) == "given (in memory)"
    spec = dataclasses.replace(_spec(), designs=(str(tmp_path / "designs" / "mine"),))
    run_mod.run_sweep(spec, out, runner=fake_runner)
    report = (out / "report.md").read_text()
    assert f"`../designs/mine`, hash `{design.hash}`" in report
    manifest = json.loads((out / "manifest.json").read_text())
    assert [r["path"] for r in manifest["designs"]] == ["../designs/mine"]


@pytest.mark.slow
def test_a_rerun_keeps_a_current_report_and_redraws_a_stale_one(tmp_path, monkeypatch):
    from lpvjax.evaluate.decisions.metrics import cell_metrics
    from lpvjax.evaluate.decisions.points import CELL_KEYS
    from lpvjax.evaluate.report import outputs
    from lpvjax.io import check_manifest

    spec = _spec()
    out = tmp_path / "o"
    first = _run(out, spec)
    assert not first.report_kept
    report = (out / "report.md").stat()
    man = json.loads((out / "manifest.json").read_text())  # as a run that synthesized its design records it
    for d in man["designs"]:
        d["path"] = f"{d['path']} (synthesized by this run)"
    (out / "manifest.json").write_text(json.dumps(man))
    again = _run(out, spec)  # nothing to simulate and nothing changed: the set is kept as it is
    assert (
        again.ran == 0 and again.report_kept and (out / "report.md").stat().st_mtime_ns == report.st_mtime_ns
    )
    assert again.metrics_table is None  # not computed for a kept report, but there on request:
    want = cell_metrics(
        first.decided,
        by=CELL_KEYS,
        level=spec.level,
        method=spec.method,
        seed=spec.seed,
        tracked=list(FakeDesign().tracked),
    )
    assert again.metrics.equals(want) and first.metrics.equals(want)
    assert set(again.files) == set(first.files) and not check_manifest(out)
    # what makes the set stale: more figure formats, a damaged file, other package code
    pdf = _run(out, spec, figure_formats=["pdf"])
    assert not pdf.report_kept and (out / "figures" / "detection_bias.pdf").exists()
    assert _run(out, spec, figure_formats=["pdf"]).report_kept
    (out / "summary.csv").write_text("damaged\n")
    assert not _run(out, spec, figure_formats=["pdf"]).report_kept and not check_manifest(out)
    monkeypatch.setattr(outputs, "code_fingerprint", lambda: "other code")
    assert not _run(out, spec, figure_formats=["pdf"]).report_kept
    back = _run(out, spec)  # PNG only again: the PDFs of the previous set are gone with it
    assert not back.report_kept and not list((out / "figures").glob("*.pdf"))
