"""The baselines tuned and validated on one pass (lpvjax.evaluate.decisions.tune_group): the payloads of tune."""

from fakesim import FakeDesign, fake_runner

from lpvjax.evaluate.decisions.tune import TuneRequest, tune
from lpvjax.evaluate.decisions.tune_group import tune_detectors

CAL = {"r_mean": [0.1] * 4, "r_std": [0.1] * 4, "innov_rms": [0.1] * 4}


def _runner(passes):
    def run(*a, **k):
        return fake_runner(*a, **k)

    def points(design, pts, n, seed, thresholds, scenario, calibration=None):
        passes.append((n, seed, [p.detector for p in pts]))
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


def _strip(payload):
    return {k: v for k, v in payload.items() if k not in ("wall_seconds", "versions")}


def test_one_pass_payloads_are_those_of_tune():
    passes = []
    kw = dict(validate_n=300, scenario={"horizon": 30.0}, det_calibration=CAL)
    got = tune_detectors(
        FakeDesign(),
        TuneRequest(400, 5, 0.05, **kw),
        detectors=("innovation", "cusum"),
        runner=_runner(passes),
    )
    assert passes == [
        (400, 5, ["innovation", "cusum"]),
        (300, 6, ["innovation", "cusum"]),
    ]  # tuning, validation
    for d, payload in zip(("innovation", "cusum"), got):
        want = tune(FakeDesign(), TuneRequest(400, 5, 0.05, detector=d, **kw), runner=fake_runner)
        assert _strip(payload) == _strip(want) and payload["detector"] == d
    assert "textbook_gate" in got[0] and "textbook_gate" not in got[1]  # the innovation test's gate


def test_a_runner_without_one_pass_tunes_one_by_one():
    calls = []
    got = tune_detectors(
        FakeDesign(),
        TuneRequest(400, 5, 0.05, validate_n=0, det_calibration=CAL),
        detectors=("innovation", "cusum"),
        runner=lambda *a, **k: fake_runner(*a, calls=calls, **k),
    )
    assert [p.detector for p in calls] == ["innovation", "cusum"] and [g["detector"] for g in got] == [
        "innovation",
        "cusum",
    ]
