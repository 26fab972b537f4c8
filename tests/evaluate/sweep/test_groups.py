"""Points that differ only in their detector flown once (lpvjax.evaluate.sweep.groups): the same point files,
threshold files and resume as one run per detector."""

import json
import tomllib

import numpy as np
import pandas as pd
import pytest
from fakesim import SPEC, FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.evaluate.sweep.engines import Job
from lpvjax.evaluate.sweep.groups import compute_group, compute_point, group_jobs

DETS = '\ndetector = ["gos", "innovation", "cusum"]\n'


def _spec(text=SPEC + DETS):
    return sweep.parse_spec(tomllib.loads(text), text, "spec.toml")


def _one_pass_runner(passes):
    """:func:`fake_runner` with a one-pass counterpart (``points``) that records the detectors of each pass."""

    def run(*a, **k):
        return fake_runner(*a, **k)

    def points(design, pts, n, seed, thresholds, scenario, calibration=None):
        passes.append([p.detector for p in pts])
        return [
            fake_runner(
                design,
                p,
                n,
                seed,
                t,
                scenario,
                **({"calibration": calibration} if p.detector != "gos" else {}),
            )
            for p, t in zip(pts, thresholds)
        ]

    run.points = points
    return run


def _sweep(out, runner, spec=None):
    return sweep.run_sweep(
        spec or _spec(),
        out,
        runner=runner,
        designs={"A": FakeDesign()},
        report=False,
    )


def _files(folder, what):
    return {f.name: f for f in sorted((folder / what).iterdir())}


def _payload(path):
    d = json.loads(path.read_text())
    d.pop("wall_seconds")  # timing: the only content that differs
    d["lpvjax_integrity"].pop("sha256")  # the checksum of the content, timing included
    return d


@pytest.mark.slow
def test_one_pass_sweep_writes_the_files_of_one_run_per_detector(tmp_path):
    calls = []
    old = _sweep(tmp_path / "old", lambda *a, **k: fake_runner(*a, calls=calls, **k))
    passes = []
    new = _sweep(tmp_path / "new", _one_pass_runner(passes))
    a, b = _files(tmp_path / "old", "points"), _files(tmp_path / "new", "points")
    assert list(a) == list(b) and len(a) == 21  # (6 faulty cells + the twin) x 3 detectors
    for name in a:
        pd.testing.assert_frame_equal(pd.read_parquet(a[name]), pd.read_parquet(b[name]), check_exact=True)
    ta, tb = _files(tmp_path / "old", "thresholds"), _files(tmp_path / "new", "thresholds")
    assert list(ta) == list(tb) and len(ta) == 3
    for name in ta:
        assert _payload(ta[name]) == _payload(tb[name])
    # every faulty cell and the twin once for its three detectors; the baselines' tuning and validation together
    flown = [p for p in passes if len(p) == 3]
    assert len(flown) == 7 and all(p == ["gos", "innovation", "cusum"] for p in flown)
    assert passes.count(["innovation", "cusum"]) == 2
    assert len(calls) == 21 + 6 and new.ran == old.ran == 21
    pd.testing.assert_frame_equal(old.metrics, new.metrics)


@pytest.mark.slow  # a second fake sweep (the fast tier keeps the equivalence test above)
def test_resume_recomputes_only_the_missing_points_of_a_group(tmp_path):
    passes = []
    run = _one_pass_runner(passes)
    _sweep(tmp_path, run)
    files = _files(tmp_path, "points")
    kept = {n: f.read_bytes() for n, f in files.items()}
    gone = sorted(files)[:2]
    for n in gone:
        files[n].unlink()
    passes.clear()
    again = _sweep(tmp_path, run)
    assert again.ran == 2 and again.skipped == 19
    assert sum(len(p) for p in passes) <= 2  # only what is missing, nothing tuned again
    assert {n: f.read_bytes() for n, f in _files(tmp_path, "points").items()} == kept
    passes.clear()
    assert _sweep(tmp_path, run).ran == 0 and passes == []  # a group all on disk: skipped


def _job(i, detector, kw, magnitude=0.5):
    pt = sweep.Point(fault_sensor=0, magnitude=magnitude, detector=detector)
    return Job(
        key=f"h{i}",
        fn=compute_point,
        index=i,
        label=f"p{i}",
        args=("A", pt, None, f"thr{i}", {"horizon": 5.0}, f"h{i}", {}, fake_runner, kw),
    )


def test_group_jobs_merges_points_that_differ_only_in_detector():
    cal = {"calibration": {"r_mean": [1.0]}}
    jobs = [
        _job(0, "gos", {}),
        _job(1, "innovation", cal),
        _job(2, "cusum", cal),
        _job(3, "gos", {}, 1.0),
        _job(4, "gos", {"onset_noise": (0, 1)}, 2.0),
        _job(5, "cusum", cal, 2.0),
    ]
    out = group_jobs(jobs)
    assert [j.fn for j in out] == [compute_group, compute_point, compute_point, compute_point]
    assert [m[0] for m in out[0].members] == ["h0", "h1", "h2"] and out[0].args[-1] == cal["calibration"]
    assert [j.key for j in out[1:]] == ["h3", "h4", "h5"]  # alone; the supervisor's loop stays alone
    other = group_jobs([_job(0, "innovation", cal), _job(1, "cusum", {"calibration": {"r_mean": [2.0]}})])
    assert [j.key for j in other] == ["h0", "h1"]  # different calibrations: not merged


def test_compute_group_without_a_one_pass_runner_is_compute_point_of_each():
    spec = _spec(SPEC.replace("seed = 3", 'seed = 3\nrules = ["window", "earliest"]') + DETS)
    d = FakeDesign()
    pts = [sweep.Point(fault_sensor=1, magnitude=0.3, onset=10.0, detector=x) for x in ("gos", "cusum")]
    thr = np.ones((4, 2))
    cal = {"r_mean": [0.1] * 4, "r_std": [0.1] * 4, "innov_rms": [0.1] * 4}
    got = compute_group(d, pts, spec, [thr, 2 * thr], spec.scenario, ["a", "b"], [{}, {}], fake_runner, cal)
    want = [
        compute_point(d, pts[0], spec, thr, spec.scenario, "a", {}, fake_runner),
        compute_point(d, pts[1], spec, 2 * thr, spec.scenario, "b", {}, fake_runner, {"calibration": cal}),
    ]
    for (t1, _), (t2, _) in zip(got, want):
        pd.testing.assert_frame_equal(t1, t2, check_exact=True)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:fault-free residual peaks cluster")  # short flights: a start-up transient
def test_real_one_pass_sweep_matches_one_run_per_detector(tmp_path, default_design):
    from lpvjax.evaluate.decisions.points import simulate_point

    text = """\
[sweep]
name = "onepass"
n = 8
seed = 7

[thresholds]
far = 0.2
tune_n = 120
validate_n = 40

[scenario]
horizon = 6.0
eval_start = 2.0

[grid]
magnitude = [0.5]
sensor = ["y"]
onset = [4.0]
detector = ["gos", "innovation", "cusum"]
"""
    spec = _spec(text)
    designs = {"default": default_design}
    kw = dict(designs=designs, report=False)
    old = sweep.run_sweep(spec, tmp_path / "old", runner=lambda *a, **k: simulate_point(*a, **k), **kw)
    new = sweep.run_sweep(spec, tmp_path / "new", **kw)
    timing = ["realizations_per_s"]
    a, b = _files(tmp_path / "old", "points"), _files(tmp_path / "new", "points")
    assert list(a) == list(b) and len(a) == 6
    for name in a:
        pd.testing.assert_frame_equal(
            pd.read_parquet(a[name]).drop(columns=timing),
            pd.read_parquet(b[name]).drop(columns=timing),
            check_exact=True,
        )
    ta, tb = _files(tmp_path / "old", "thresholds"), _files(tmp_path / "new", "thresholds")
    assert list(ta) == list(tb) and len(ta) == 3
    for name in ta:
        assert _payload(ta[name]) == _payload(tb[name])
    assert old.ran == new.ran == 6
