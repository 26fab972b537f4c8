"""``lpvjax compare`` and ``compare --agreement`` read the points a sweep's report is of (its manifest names
them), checked, and pair only sweeps that flew the same flights (same n, seeds, grid)."""

from __future__ import annotations

import json
import tomllib

import pytest
from cli_util import one_line_error, run_cli
from fakesim import FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.errors import ConfigError
from lpvjax.evaluate.report.agreement import agreement
from lpvjax.evaluate.report.compare import load_run
from lpvjax.io import MANIFEST

SPEC = """\
[sweep]
name = "tiny"
n = {n}
seed = 3
rules = ["window"]

[thresholds]
file = "{thr}"

[scenario]
horizon = 30.0
eval_start = 2.0

[grid]
fault_type = ["{ftype}"]
magnitude = [0.3, 1.0]
sensor = ["x"]
onset = [10.0]
"""


@pytest.fixture
def fake_report(monkeypatch):
    import lpvjax.evaluate.report.outputs as outputs

    monkeypatch.setattr(outputs, "write_figures", lambda *a, **k: [])  # the tables are what is compared


def _sweep(tmp_path, out, n=16, ftype="bias", dtype="float64"):
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [2.0] * 4, "persistence": 1}))
    text = SPEC.format(n=n, thr=thr, ftype=ftype)
    spec = sweep.parse_spec(tomllib.loads(text), text, "s.toml").with_overrides(dtype=dtype)
    return sweep.run_sweep(spec, out, runner=fake_runner, designs={"A": FakeDesign()})


@pytest.mark.slow  # 2.5-4 s each: a fake sweep's report written and compared
def test_compare_reads_only_the_points_of_the_report(tmp_path, capsys, fake_report):
    a, b = tmp_path / "a", tmp_path / "b"
    _sweep(tmp_path, a, n=16)
    new = _sweep(tmp_path, a, n=8)  # another spec into the same folder (--force): the n = 16 points stay
    assert len(list((a / "points").glob("*.parquet"))) == 6
    assert json.loads((a / MANIFEST).read_text())["points"] == sorted(set(new.decided["point_hash"]))
    assert len(load_run(a)) == 3 * 8  # the report's three points of 8 flights
    _sweep(tmp_path, b, n=8)
    res = agreement(a, b)
    assert res["flights"] == 3 * 8 and res["criterion_met"]  # each flight of the three cells paired once
    code, out, err = run_cli(["compare", a, b], capsys)
    assert code == 0 and "mcnemar" in out, err


@pytest.mark.slow  # 2.5-4 s each: a fake sweep's report written and compared
def test_compare_refuses_a_damaged_or_missing_point_of_the_report(tmp_path, capsys, fake_report):
    a, b = tmp_path / "a", tmp_path / "b"
    run = _sweep(tmp_path, a)
    _sweep(tmp_path, b)
    first = a / "points" / f"{sorted(set(run.decided['point_hash']))[0]}.parquet"
    data = first.read_bytes()
    first.write_bytes(data[:-200] + bytes(200))
    code, _, err = run_cli(["compare", a, b], capsys)
    one_line_error(code, err, f"compare: {first} is damaged", f"re-run the sweep in {a}")
    first.unlink()
    code, _, err = run_cli(["compare", a, b, "--agreement"], capsys)
    one_line_error(code, err, f"compare: {first}, a point of {a}'s report, is missing")


@pytest.mark.slow  # 2.3-2.5 s a case
@pytest.mark.parametrize(
    "other, said",
    [({"n": 1}, "n 16 vs 1"), ({"ftype": "drift"}, 'grid {"fault_type": ["bias"]')],
)
def test_agreement_refuses_sweeps_of_different_specs(other, said, tmp_path, capsys, fake_report):
    a, b = tmp_path / "a", tmp_path / "b"
    _sweep(tmp_path, a)
    _sweep(tmp_path, b, **other)
    with pytest.raises(ConfigError, match="different specs"):
        agreement(a, b)
    code, _, err = run_cli(["compare", a, b, "--agreement"], capsys)
    one_line_error(code, err, "A and B are sweeps of different specs", said, "only --dtype may differ")


@pytest.mark.slow  # 2.5-4 s each: a fake sweep's report written and compared
def test_agreement_pairs_sweeps_of_one_spec_in_two_precisions(tmp_path, fake_report):
    a, b = tmp_path / "a", tmp_path / "b"
    _sweep(tmp_path, a, dtype="float64")
    _sweep(tmp_path, b, dtype="float32")
    res = agreement(a, b)
    assert res["flights"] == 3 * 16 and res["disagree"]["any"] == 0 and res["criterion_met"]
