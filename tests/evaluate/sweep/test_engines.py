"""Sweep engines on the fake simulator: the Dask engine gives the serial engine's tables, resumes
the same way, survives a lost worker and does not retry deliberate errors."""

from __future__ import annotations

import functools
import tomllib

import pandas as pd
import pytest
from fakesim import SPEC, FakeDesign, broken_runner, dying_runner, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.errors import ConfigError
from lpvjax.evaluate.sweep.engines import DaskEngine, SerialEngine, WorkerSetup, make_engine


def _spec():
    return sweep.parse_spec(tomllib.loads(SPEC), SPEC, "spec.toml")


def _run(out, runner=fake_runner, engine=None, **kw):
    return sweep.run_sweep(
        _spec(),
        out,
        runner=runner,
        designs={"A": FakeDesign()},
        engine=engine,
        **kw,
    )


def _same(a, b):
    """Point tables and cell metrics identical (the per-point speed column is a timing, left out)."""
    pd.testing.assert_frame_equal(
        a.decided.drop(columns="realizations_per_s"), b.decided.drop(columns="realizations_per_s")
    )
    pd.testing.assert_frame_equal(a.metrics, b.metrics)


@pytest.fixture(scope="module")
def cluster():
    """One local cluster of 2 spawned single-threaded workers for this module (no persistent cache)."""
    pytest.importorskip("distributed")
    eng = make_engine("dask", workers=2, compile_cache="none")
    assert isinstance(eng, DaskEngine) and eng.workers == 2
    assert eng.setup == WorkerSetup(x64=True, compile_cache=None)
    yield eng
    eng.close()


@pytest.mark.slow
def test_serial_engine_is_the_default_loop(tmp_path):
    from lpvjax.cli.sweep import ENGINES as CLI_ENGINES  # the CLI's light copy (no import at --help)
    from lpvjax.evaluate.sweep.engines import ENGINES

    assert CLI_ENGINES == ENGINES
    a = _run(tmp_path / "a", report=False)
    b = _run(tmp_path / "b", engine=SerialEngine(), report=False)
    _same(a, b)
    assert (a.ran, b.ran) == (7, 7)


@pytest.mark.slow
def test_dask_engine_matches_serial_and_resumes(tmp_path, cluster):
    serial = _run(tmp_path / "s", report=False)
    d = _run(tmp_path / "d", engine=cluster, report=False)
    _same(serial, d)
    names = sorted(p.name for p in (tmp_path / "s" / "points").glob("*.parquet"))
    assert names == sorted(p.name for p in (tmp_path / "d" / "points").glob("*.parquet")) and len(names) == 7
    assert {i["key"] for i in cluster.task_info[-7:]} == {n.removesuffix(".parquet") for n in names}
    # finished points are skipped on a re-run, whichever engine wrote them
    for name in names[:2]:
        (tmp_path / "d" / "points" / name).unlink()
    again = _run(tmp_path / "d", engine=cluster, report=False)
    assert (again.ran, again.skipped) == (2, 5)
    _same(serial, again)


@pytest.mark.slow
def test_deliberate_error_is_raised_not_retried(tmp_path, cluster):
    with pytest.raises(ConfigError, match="simulator: boom"):
        _run(tmp_path / "d", runner=broken_runner, engine=cluster, report=False)
    # the points that finished before the error stay on disk (never the failing ones)
    done = list((tmp_path / "d" / "points").glob("*.parquet"))
    assert len(done) <= 5 and not list((tmp_path / "d" / "points").glob(".*.tmp"))


@pytest.mark.slow
def test_lost_worker_is_retried(tmp_path, cluster):
    marker = tmp_path / "worker-died"
    d = _run(
        tmp_path / "d",
        runner=functools.partial(dying_runner, marker=str(marker)),
        engine=cluster,
        report=False,
    )
    assert marker.exists()  # a worker process did exit mid-point; its point ran again on a worker
    assert d.ran == 7
    _same(_run(tmp_path / "s", report=False), d)


@pytest.mark.slow
def test_dask_engine_runs_one_pass_groups_as_serial(tmp_path, cluster):
    from fakesim import one_pass_runner

    text = SPEC + '\ndetector = ["gos", "innovation", "cusum"]\n'
    spec = sweep.parse_spec(tomllib.loads(text), text, "spec.toml")
    kw = dict(runner=one_pass_runner, designs={"A": FakeDesign()}, report=False)
    serial = sweep.run_sweep(spec, tmp_path / "s", **kw)
    d = sweep.run_sweep(spec, tmp_path / "d", engine=cluster, **kw)
    _same(serial, d)
    keys = [i["key"] for i in cluster.task_info[-7:]]
    assert (
        d.ran == 21 and len(set(keys)) == 7 and all(k.endswith("-3") for k in keys)
    )  # a task per group of three
