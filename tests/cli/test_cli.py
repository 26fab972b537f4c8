"""CLI: design/verify happy path and one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lpvjax.cli.main import main
from lpvjax.io import file_sha256


def run_cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "args, match",
    [
        (["design", "--sensors", "x,y,zz"], "unknown state 'zz'"),
        (["design", "--vertices", ""], "psi_vertices is empty"),
        (["design", "--vertices", "0,0.5,0"], "duplicates"),
        (["design", "--disk", "0.5,0.6"], "left half-plane"),
        (["design", "--alpha", "-1"], "alpha"),
        (["design", "--sensors", "x,y,psi"], "unobservable"),
        (["design", "--vertices", "a,b"], "--vertices"),
    ],
)
def test_design_bad_input_is_one_line_exit_2(args, match, capsys, tmp_path):
    code, out, err = run_cli(args + ["--out", str(tmp_path / "d")], capsys)
    assert code == 2
    assert match in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_literal_paper_coordinates_fail_cleanly(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "lpvjax", "design", "--coordinates", "paper", "--out", str(tmp_path / "d")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2
    assert "LMI observer" in r.stderr and "heading" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_verify_passes_and_fails_loudly(design_dir, tmp_path, capsys):
    code, out, err = run_cli(["verify", design_dir], capsys)
    assert code == 0 and "certificates passed" in out
    # break a copy: push an observer pole outside the disk
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(design_dir, bad)
    with np.load(bad / "design.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["observer_N"] = arrays["observer_N"] + 0.7 * np.eye(12)
    np.savez(bad / "design.npz", **arrays)
    code, out, err = run_cli(["verify", str(bad)], capsys)
    # design.json still records the old file's hash: refused before any certificate
    assert code == 2 and "not from one save" in err and len(err.strip().splitlines()) == 1
    meta = json.loads((bad / "design.json").read_text())
    meta["design_hash"] = file_sha256(bad / "design.npz")
    (bad / "design.json").write_text(json.dumps(meta))
    code, out, err = run_cli(["verify", str(bad)], capsys)
    assert code == 2 and "observer_disk" in err
    code, out, err = run_cli(["verify", str(tmp_path / "missing")], capsys)
    assert code == 2 and "not found" in err


@pytest.mark.parametrize(
    "args, match",
    [
        (["tune", "--n", "300", "--far", "0.05", "--detector", "cusum"], "needs --calibration GOS_THR.json"),
        (["tune", "--n", "300", "--far", "0.05", "--calibration", "x.json"], "the GOS needs none"),
    ],
)
def test_tune_detector_options_are_checked_before_any_work(args, match, capsys, tmp_path):
    code, out, err = run_cli(
        args + ["--design", str(tmp_path / "nodesign"), "--out", str(tmp_path / "t.json")], capsys
    )
    assert code == 2 and match in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "t.json").exists() and not (tmp_path / "nodesign").exists()


def test_simulate_baseline_detector_needs_its_thresholds(capsys, tmp_path, design_dir):
    code, out, err = run_cli(
        [
            "simulate",
            "--design",
            str(design_dir),
            "--detector",
            "innovation",
            "--n",
            "2",
            "--out",
            str(tmp_path / "s"),
        ],
        capsys,
    )
    assert code == 2 and "needs --thresholds THR.json from 'lpvjax tune --detector innovation'" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_simulate_warns_when_the_vehicle_is_lost_without_diverging(tmp_path, capsys, design_dir):
    """No thrust after 2 s: the vehicle sinks tens of metres below its set point within the flight; no position
    reaches the divergence bound, so every flight is "ok" in the table, and the command says they were lost."""
    sc = tmp_path / "sink.toml"
    sc.write_text("horizon = 8.0\neval_start = 1.0\n[disturbance]\nthrust_decay = 0.5\n")
    code, out, err = run_cli(
        [
            "simulate",
            "--design",
            str(design_dir),
            "--scenario",
            str(sc),
            "--n",
            "2",
            "--out",
            str(tmp_path / "s"),
        ],
        capsys,
    )
    assert code == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["status_counts"].get("ok") == 2 and summary["lost_control"] == 2
    assert "warning: 2/2 realizations lost control without diverging" in err


@pytest.mark.slow
def test_tune_flies_in_the_precision_asked_and_records_it(tmp_path, capsys, design_dir):
    """float32 by default, as the sweeps tune; --dtype float64 flies the reference precision; the file says which."""
    sc = tmp_path / "free.toml"
    sc.write_text("horizon = 6.0\neval_start = 3.0\n")
    for dtype in (None, "float64"):
        out = tmp_path / f"thr-{dtype}.json"
        args = ["tune", "--design", str(design_dir), "--scenario", str(sc), "--n", "60", "--far", "0.1"]
        args += ["--validate-n", "0", "--out", str(out), "-q"] + (["--dtype", dtype] if dtype else [])
        code, _, err = run_cli(args, capsys)
        assert code == 0, err
        assert json.loads(out.read_text())["dtype"] == (dtype or "float32")
