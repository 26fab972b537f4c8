"""``lpvjax sweep --engine dask``: the real simulator gives bit-identical point tables and metrics
on a 2-worker local cluster (resume and lost workers: tests/evaluate/sweep/test_engines.py), and every bad engine
option is one line with exit code 2 before any work."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pandas as pd
import pytest

from lpvjax.cli.main import main

#: every test here starts a local Dask cluster of worker processes: the slow tier
pytestmark = pytest.mark.slow

#: 3 points (x bias 0.5 and 1.0, their fault-free twin) of 8 short flights at fixed thresholds (no tuning).
SPEC = """\
[sweep]
name = "dask-tiny"
n = 8
seed = 5
rules = ["window", "earliest"]  # fixed thresholds carry no onset statistics for the directional rule

[thresholds]
file = "{thr}"

[scenario]
horizon = 12.0
eval_start = 2.0

[grid]
magnitude = [0.5, 1.0]
sensor = ["x"]
onset = [6.0]
"""


def _spec_file(tmp_path):
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [0.5] * 4, "persistence": 1}))
    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC.format(thr=thr))
    return spec


def _run_cli(args, capsys):
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's usage errors (one line, exit 2)
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(code, err, *needles):
    assert code == 2, err
    assert (
        len(err.strip().splitlines()) == 1 and err.startswith("lpvjax: error: ") and "Traceback" not in err
    ), err
    for n in needles:
        assert n in err, err


def _points(folder):
    return {
        p.name: pd.read_parquet(p).drop(columns="realizations_per_s")  # a timing, not a result
        for p in sorted((folder / "points").glob("*.parquet"))
    }


def _dask_cli(args, env):
    """The CLI in a fresh process, as a user runs it (JAX configured once; the cluster's workers spawned)."""
    r = subprocess.run(
        [sys.executable, "-m", "lpvjax", "sweep", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def test_dask_engine_is_bit_identical_to_serial(design_dir, tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = _spec_file(tmp_path)
    code, out, _ = _run_cli(
        ["sweep", spec, "--out", tmp_path / "serial", "--design", design_dir, "-q"], capsys
    )
    assert code == 0 and out.startswith("3 points simulated, 0 reused")
    cache = tmp_path / "jax-cache"
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)
    }  # this lpvjax, in the workers too
    dask = ["--engine", "dask", "--workers", 2, "--compile-cache", cache, "--design", design_dir]
    r = _dask_cli([spec, "--out", tmp_path / "dask", *dask], env)
    assert r.stdout.startswith("3 points simulated, 0 reused")
    assert "compile seconds per process" in r.stderr
    serial, par = _points(tmp_path / "serial"), _points(tmp_path / "dask")
    assert list(serial) == list(par) and len(serial) == 3  # the same point files (same hashes) ...
    for name in serial:  # ... with the same bits
        pd.testing.assert_frame_equal(serial[name], par[name], check_exact=True)
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "serial" / "results.parquet"),
        pd.read_parquet(tmp_path / "dask" / "results.parquet"),
        check_exact=True,
    )
    assert any(cache.glob("*batch*")), sorted(
        cache.iterdir()
    )  # the compiled simulator is in the persistent cache


@pytest.fixture
def no_sweep(monkeypatch):
    """Make running a sweep fail the test: the option errors must come before it."""
    import lpvjax.evaluate.run

    def forbidden(*a, **k):
        raise AssertionError("the sweep started before the error")

    monkeypatch.setattr(lpvjax.evaluate.run, "run_sweep", forbidden)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "opts, needles",
    [
        (["--workers", "0"], ["--workers", "an integer >= 1"]),
        (["--engine", "foo"], ["--engine", "invalid choice"]),
        (["--scheduler", "tcp://127.0.0.1:8786"], ["--scheduler", "applies to --engine dask only"]),
        (["--workers", "2"], ["--workers", "applies to --engine dask only"]),
        (
            ["--engine", "dask", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"],
            ["--workers", "not both"],
        ),
        (["--engine", "dask", "--scheduler", "nonsense"], ["--scheduler nonsense", "tcp://HOST:PORT"]),
        (
            ["--engine", "dask", "--scheduler", "CLOSED", "--connect-timeout", "1"],
            ["cannot connect within 1 s"],
        ),
    ],
)
def test_bad_engine_options_are_one_line_exit_2(opts, needles, tmp_path, capsys, no_sweep):
    if "CLOSED" in opts or "--scheduler" in opts and "dask" in opts:
        pytest.importorskip("distributed")
    opts = [f"tcp://127.0.0.1:{_closed_port()}" if o == "CLOSED" else o for o in opts]
    code, _, err = _run_cli(["sweep", "--out", tmp_path / "o", *opts], capsys)
    _one_line_error(code, err, *needles)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_dask_missing_says_how_to_install(tmp_path, capsys, monkeypatch, no_sweep):
    monkeypatch.setitem(
        sys.modules, "distributed", None
    )  # what an environment without Dask sees: ImportError
    code, _, err = _run_cli(["sweep", "--out", tmp_path / "o", "--engine", "dask", "--workers", "2"], capsys)
    _one_line_error(code, err, "--engine dask", "Dask is not installed", "pip install 'lpvjax[dask]'")
