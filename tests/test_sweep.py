"""Sweep spec validation, resume after interrupt, stale-point protection (fake simulator)."""

import functools
import tomllib

import numpy as np
import pandas as pd
import pytest

from lpvjax import sweep
from lpvjax.errors import ConfigError
from tests.fakesim import FakeDesign, fake_runner

SPEC = """\
[sweep]
name = "t"
n = 40
seed = 3

[thresholds]
far = 0.05
tune_n = 400
validate_n = 400

[scenario]
horizon = 30.0
eval_start = 2.0

[grid]
magnitude = [0.1, 0.3, 1.0]
sensor = ["x", 2]
onset = [10.0]
"""


def _spec(text=SPEC, **over):
    return sweep.parse_spec(tomllib.loads(text), text, "spec.toml")


@pytest.mark.parametrize("text,match", [
    (SPEC.replace("seed = 3", "seed = 3\nbogus = 1"), r"spec.toml:5: \[sweep\] bogus: unknown key"),
    (SPEC.replace("n = 40\n", "n = \"forty\"\n"), r"spec.toml:3: \[sweep\] n: must be an integer"),
    (SPEC.replace("magnitude = [0.1, 0.3, 1.0]", "magnitude = []"), r"spec.toml:\d+: \[grid\] magnitude: empty grid"),
    (SPEC.replace("far = 0.05", "far = 1.5"), r"\[thresholds\] far: false-alarm target must be in \(0, 1\)"),
    (SPEC + "\n[extra]\nx = 1\n", r"spec.toml:\d+: unknown table or key 'extra'"),
    (SPEC.replace("onset = [10.0]", "onset = [50.0]"), r"\[grid\] onset: onset 50.0 s is outside"),
    (SPEC.replace('sensor = ["x", 2]', 'sensor = ["x", 2.5]'), r"\[grid\] sensor: must be a list of sensor names"),
    (SPEC.replace("magnitude = [0.1, 0.3, 1.0]\n", ""), r"\[grid\] magnitude: missing"),
])
def test_spec_errors_name_key_and_line(text, match):
    with pytest.raises(ConfigError, match=match):
        _spec(text)


def test_spec_files_in_repo_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for f in sorted((root / "sweeps").glob("*.toml")):
        s = sweep.load_spec(f)
        assert s.grid["magnitude"], f
    assert sweep.default_spec().n >= 64


def test_expand_adds_fault_free_counterparts():
    s = _spec(SPEC.replace("onset = [10.0]", "onset = [10.0]\npersistence = [1, 3]"))
    pts = sweep.expand(s, ["x", "y", "z", "psi"], ["A"])
    faulty = [p for p in pts if p.fault_sensor >= 0]
    free = [p for p in pts if p.fault_sensor < 0]
    assert len(faulty) == 3 * 2 * 2 and len(free) == 2
    assert {p.fault_sensor for p in faulty} == {0, 2}


def _run(tmp, spec, runner=fake_runner, **kw):
    return sweep.run_sweep(spec, tmp, runner=runner, designs={"A": FakeDesign()}, progress=False,
                           log=lambda s: None, **kw)


def test_sweep_outputs_and_resume_after_interrupt(tmp_path):
    spec = _spec()
    full = _run(tmp_path / "full", spec)
    n_points = full.ran
    assert n_points == 3 * 2 + 1 and full.skipped == 0
    for f in ("results.parquet", "summary.csv", "report.md", "figures/detection_bias.png",
              "figures/detection_bias.pdf", "figures/roc_bias.png", "figures/far_calibration.png"):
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


def test_changed_spec_does_not_reuse_stale_points(tmp_path):
    _run(tmp_path, _spec())
    changed = _run(tmp_path, _spec(SPEC.replace("n = 40", "n = 41")), report=False)
    assert changed.skipped == 0 and changed.ran == 7
    assert (changed.decided.groupby("point_hash").size() == 41).all()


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
    from lpvjax.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC.replace("[grid]", "[grid]\nmagnitudes = [1.0]"))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.toml:16: [grid] magnitudes: unknown key" in err
    assert not (tmp_path / "o").exists()
