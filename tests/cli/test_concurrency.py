"""Commands sharing a folder: a second command into a folder in use touches nothing of the first one's, and a
command cleans up only what this project wrote there (the names its folder lock registers), after taking it."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_util import one_line_error, run_cli
from fakesim import FakeDesign, fake_runner

from lpvjax.errors import ConfigError
from lpvjax.io import LOCK_NAME, MANIFEST, atomic_path, check_manifest, folder_lock, output_set

REPORT_FILES = ("report.md", "summary.csv", "results.parquet", "mdf.csv", "claims.csv", "confusion.csv")

TINY = """\
[sweep]
name = "tiny"
n = 20
seed = 3
rules = ["window"]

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


def _tiny_spec(tmp_path: Path) -> Path:
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [2.0] * 4, "persistence": 1}))
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY.format(thr=thr))
    return spec


def _fake_sweep(monkeypatch, runner=fake_runner) -> None:
    import lpvjax.evaluate.run as sw

    monkeypatch.setattr(sw, "simulate_point", runner)
    monkeypatch.setattr(sw, "resolve_design", lambda *a, **k: FakeDesign())


def _running_sweep_leftovers(out: Path) -> tuple[Path, Path]:
    """What a sweep at work has in ``out``: its report being written (a staging folder without a manifest yet)
    and a point being written."""
    staging = out / ".staging-k2j4h6g8"
    staging.mkdir(parents=True)
    (staging / "summary.csv").write_text("a,b\n1,2\n")
    (out / "points").mkdir()
    temp = out / "points" / ".0123456789abcdef.parquet.Ab3_x9Zq.tmp"
    temp.write_bytes(b"PAR1")
    return staging, temp


@pytest.mark.parametrize(
    "cmd",
    [
        ["simulate", "--design", "nonexist", "--scenario", "fault-free", "--n", "8"],
        ["sweep", "SPEC"],
        ["paper"],
    ],
)
def test_a_second_command_into_a_folder_in_use_leaves_the_first_ones_files(cmd, tmp_path, capsys, no_work):
    out = tmp_path / "s"
    staging, temp = _running_sweep_leftovers(out)
    cmd = [str(_tiny_spec(tmp_path)) if a == "SPEC" else a for a in cmd]
    with open(out / LOCK_NAME, "a+") as first:  # the running sweep (another process) holds the lock
        fcntl.flock(first.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        first.write(f"{os.getpid()}\n")
        first.flush()
        code, _, err = run_cli(cmd + ["--out", out], capsys)
        one_line_error(code, err, f"--out {out} is in use by PID {os.getpid()}")
        assert (staging / "summary.csv").read_text() == "a,b\n1,2\n" and temp.read_bytes() == b"PAR1"


def test_a_failing_command_leaves_files_of_the_writers_patterns_that_are_not_its_own(tmp_path, capsys):
    out = tmp_path / "mine"
    mine = [out / ".staging-photos", out / ".notes.abcdefgh.tmp", out / "sub" / ".draft.ABCDEFGH.tmp"]
    mine[0].mkdir(parents=True)
    (mine[0] / "a.jpg").write_bytes(b"jpg")
    for f in mine[1:]:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("mine")
    code, _, err = run_cli(
        ["simulate", "--design", "nonexist", "--scenario", "fault-free", "--n", "8", "--out", out], capsys
    )
    assert code == 2, err
    assert all(p.exists() for p in mine) and (mine[0] / "a.jpg").exists()
    assert not (out / LOCK_NAME).exists()  # the lock it took is gone with it


def test_tune_leaves_the_temporary_looking_files_beside_its_out_file(tmp_path, capsys):
    beside = tmp_path / ".thr.json.abcdefgh.tmp"
    beside.write_text("mine")
    code, _, err = run_cli(
        ["tune", "--design", "nonexist", "--n", "8", "--far", "0.05", "--out", tmp_path / "thr.json"], capsys
    )
    assert code == 2, err
    assert beside.read_text() == "mine"


@pytest.mark.slow
def test_a_sweep_keeps_the_users_files_and_a_failing_one_removes_its_lock(tmp_path, capsys, monkeypatch):
    spec = _tiny_spec(tmp_path)
    out = tmp_path / "sw"
    (out / "points").mkdir(parents=True)
    mine = out / "points" / ".notes.abcdefgh.tmp"
    mine.write_text("mine")

    def failing(*a, **k):
        raise ConfigError("the simulator refused this point")

    _fake_sweep(monkeypatch, failing)
    code, _, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    one_line_error(code, err, "the simulator refused this point")
    assert not (out / LOCK_NAME).exists() and mine.read_text() == "mine"
    _fake_sweep(monkeypatch)
    code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated"), err
    assert check_manifest(out) == [] and mine.read_text() == "mine" and not (out / LOCK_NAME).exists()


def test_the_next_holder_removes_only_what_a_killed_holder_registered(tmp_path):
    out = tmp_path / "o"
    (out / "points").mkdir(parents=True)
    killed = out / "points" / ".p.parquet.Ab3_x9Zq.tmp"
    staged = out / ".staging-abc12345"
    done = out / ".staging-def67890"
    for st in (staged, done):
        st.mkdir()
    (staged / "summary.csv").write_text("half")
    (done / "report.md").write_text("new report")
    (done / MANIFEST).write_text(json.dumps({"files": {"report.md": "0" * 64}}))
    killed.write_bytes(b"PAR1")
    mine = [out / "points" / ".q.parquet.Zz3_x9Zq.tmp", out / ".staging-mine"]
    mine[0].write_bytes(b"mine")
    mine[1].mkdir()
    outside = tmp_path / ".x.abcdefgh.tmp"  # a registered name outside the folder is never followed
    outside.write_text("mine")
    (out / LOCK_NAME).write_text(
        "4242\npoints/.p.parquet.Ab3_x9Zq.tmp\n.staging-abc12345\n.staging-def67890\n../.x.abcdefgh.tmp\n"
    )
    from lpvjax.io import take_recovery_notes

    with folder_lock(out):
        notes = take_recovery_notes(out)
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    assert sorted(notes) == ["completed .staging-def67890", "discarded .staging-abc12345"]
    assert not killed.exists() and not staged.exists() and not done.exists()
    assert (out / "report.md").read_text() == "new report"
    assert all(p.exists() for p in mine) and outside.exists()
    assert not (out / LOCK_NAME).exists()


def test_the_lock_names_what_its_holder_writes_and_keeps_it_when_left_behind(tmp_path):
    out = tmp_path / "o"
    with folder_lock(out):
        with atomic_path(out / "points" / "a.parquet") as tmp:
            tmp.write_bytes(b"x")
            assert (out / LOCK_NAME).read_text().splitlines()[1:] == [tmp.relative_to(out).as_posix()]
        with pytest.raises(RuntimeError):
            with output_set(out) as staging:
                (staging / "r.md").write_text("r")
                raise RuntimeError("killed")
        assert staging.relative_to(out).as_posix() in (out / LOCK_NAME).read_text().splitlines()
        left = out / ".staging-left0000"  # as if a kill had left it: registered, still there at the end
        left.mkdir()
        from lpvjax.io import _register

        _register(left)
    assert (out / "points" / "a.parquet").read_bytes() == b"x" and not staging.exists()
    assert (out / LOCK_NAME).read_text().splitlines()[-1] == ".staging-left0000"  # kept for the next holder
    with folder_lock(out):
        pass
    assert not left.exists() and not (out / LOCK_NAME).exists()


# ------------------------------------------------------------------ a sweep in another process
SLOW_SWEEP = """
import sys, time
sys.path[:0] = {paths!r}
import lpvjax.evaluate.run as sw
import lpvjax.evaluate.report.outputs as outputs
from fakesim import FakeDesign, fake_runner
from lpvjax.cli.main import main

sw.simulate_point = fake_runner
sw.resolve_design = lambda *a, **k: FakeDesign()
write_tables = outputs._write_tables


def slow_tables(*a, **k):  # the report in progress stays in its staging folder a while
    got = write_tables(*a, **k)
    time.sleep(1.5)
    return got


outputs._write_tables = slow_tables
sys.exit(main(["sweep", {spec!r}, "--out", {out!r}, "-q"]))
"""


@pytest.mark.slow
def test_a_second_command_while_a_sweep_writes_its_report_leaves_it_complete(tmp_path, capsys, monkeypatch):
    spec = _tiny_spec(tmp_path)
    tests = str(Path(__file__).resolve().parents[1])
    paths = [str(Path(__file__).resolve().parents[2]), tests]
    _fake_sweep(monkeypatch)
    tries = int(os.environ.get("LPVJAX_RACE_TRIES", "1"))  # a loop of many tries: LPVJAX_RACE_TRIES=20
    for k, second in enumerate(["sweep", "simulate", "tune"] * tries):  # each try: a sweep in another process
        out = tmp_path / f"s{k}"
        script = SLOW_SWEEP.format(paths=paths, spec=str(spec), out=str(out))
        proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while not any(f.is_file() for f in out.glob(".staging-*/*")):  # its report is being written
            assert proc.poll() is None and time.monotonic() - t0 < 120, proc.stderr and proc.stderr.read()
            time.sleep(0.02)
        cmd = {
            "sweep": ["sweep", spec, "--out", out],
            "simulate": ["simulate", "--design", "nonexist", "--scenario", "fault-free", "--out", out],
            "tune": ["tune", "--design", "nonexist", "--n", "8", "--far", "0.05", "--out", out / "thr.json"],
        }[second]
        code, _, err = run_cli(cmd, capsys)
        assert code == 2 and "Traceback" not in err, err
        assert proc.wait(timeout=120) == 0, proc.stderr and proc.stderr.read()
        assert check_manifest(out) == [], second
        files = json.loads((out / MANIFEST).read_text())["files"]
        assert all(f in files and (out / f).is_file() for f in REPORT_FILES), (second, sorted(files))
