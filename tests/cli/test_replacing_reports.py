"""A finished sweep report is replaced only with ``--force`` when what it is of changes: the spec, and the
contents of its design folders (their design hash, not only their path) and of its thresholds file."""

from __future__ import annotations

import json

from cli_util import one_line_error, run_cli
from fakesim import FakeDesign, fake_runner

from lpvjax.io import MANIFEST, check_manifest

SPEC = """\
[sweep]
name = "tiny"
n = 20
seed = 3
rules = ["window"]

[design]
paths = ["{design}"]

[thresholds]
file = "{thr}"

[scenario]
horizon = 30.0
eval_start = 2.0

[grid]
magnitude = [0.3, 1.0]
sensor = ["x"]
onset = [10.0]
"""


def test_a_report_is_not_replaced_when_its_design_folders_contents_change(tmp_path, capsys, monkeypatch):
    import lpvjax.evaluate.report.outputs as outputs
    import lpvjax.evaluate.run as sw

    monkeypatch.setattr(outputs, "write_figures", lambda *a, **k: [])  # the tables are what is checked

    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [2.0] * 4, "persistence": 1}))
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(design=tmp_path / "ds", thr=thr))
    held = {"tag": "A"}  # the design folder's contents: design A, then another design's files copied in
    monkeypatch.setattr(sw, "simulate_point", fake_runner)
    monkeypatch.setattr(sw, "resolve_design", lambda *a, **k: FakeDesign(held["tag"]))
    out = tmp_path / "o"
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated"), err
    before = {f: (out / f).read_bytes() for f in ("report.md", "summary.csv", MANIFEST)}
    held["tag"] = "B"
    code, _, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    one_line_error(code, err, f"--out {out} holds the report of design", "fake-design-", "--force")
    assert {f: (out / f).read_bytes() for f in before} == before and check_manifest(out) == []
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q", "--force"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated"), err
    designs = json.loads((out / MANIFEST).read_text())["designs"]
    assert [d["design_hash"] for d in designs] == ["fake-design-B"]
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)  # the same design: resumed
    assert code == 0 and stdout.startswith("0 points simulated, 3 reused"), err


def test_a_report_is_not_replaced_when_its_thresholds_files_contents_change(tmp_path, capsys, monkeypatch):
    # the spec hash covers the thresholds file's path: its contents are recorded in the manifest too
    import lpvjax.evaluate.report.outputs as outputs
    import lpvjax.evaluate.run as sw

    monkeypatch.setattr(outputs, "write_figures", lambda *a, **k: [])
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [2.0] * 4, "persistence": 1}))
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(design=tmp_path / "ds", thr=thr))
    monkeypatch.setattr(sw, "simulate_point", fake_runner)
    monkeypatch.setattr(sw, "resolve_design", lambda *a, **k: FakeDesign())
    out = tmp_path / "o"
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated"), err
    before = {f: (out / f).read_bytes() for f in ("report.md", "summary.csv", MANIFEST)}
    thr.write_text(json.dumps({"thresholds": [3.0] * 4, "persistence": 1}))
    code, _, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    one_line_error(code, err, f"--out {out} holds the report of thresholds file {thr} as it was", "--force")
    assert {f: (out / f).read_bytes() for f in before} == before and check_manifest(out) == []
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q", "--force"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated"), err
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)  # the same contents: resumed
    assert code == 0 and stdout.startswith("0 points simulated, 3 reused"), err
