"""Several detectors in one flight (lpvjax.sim.multi): bit-identical to one run per detector."""

import numpy as np
import pandas as pd
import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim import Scenario, SimOptions, make_plan, simulate, simulate_detectors
from lpvjax.sim.multi import multi_plan

DETS = ("gos", "innovation", "cusum")
SC = {
    "horizon": 3.0,
    "eval_start": 0.5,
    "faults": [
        {
            "type": {"choice": ["bias", "drift"]},
            "sensor": "any",
            "onset": {"uniform": [1.0, 2.0]},
            "magnitude": {"uniform": [0.05, 0.6]},
        }
    ],
}
CAL = {"r_mean": [0.02] * 4, "r_std": [0.01] * 4, "innov_rms": [0.02] * 4}
#: Low enough that every detector alarms on some flights and columns, not on all.
THR = {"gos": [0.05] * 4, "innovation": [4.0] * 4, "cusum": [20.0] * 4}


def _same(a, b):
    """Every accumulator field, the table and the thresholds of two results: the same bits."""
    for name in ("peaks", "alarms", "tracking"):
        for field in getattr(a, name)._fields:
            x, y = getattr(getattr(a, name), field), getattr(getattr(b, name), field)
            assert np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True), f"{name}.{field}"
    pd.testing.assert_frame_equal(a.table, b.table, check_exact=True)
    assert np.array_equal(a.thresholds, b.thresholds)
    assert a.meta["config_hash"] == b.meta["config_hash"]


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_one_pass_is_bit_identical_to_one_run_per_detector(default_design, tmp_path):
    sc = Scenario.from_dict(SC)
    opts = SimOptions(n=10, seed=3, chunk=6, persistence=2)  # two chunks: the split of every chunk's output
    multi = simulate_detectors(
        default_design, sc, opts, DETS, [THR[d] for d in DETS], calibration=CAL, chunk_dir=tmp_path / "chunks"
    )
    for d, res in zip(DETS, multi):
        one = simulate(default_design, sc, opts.replace(detector=d), thresholds=THR[d], calibration=CAL)
        _same(res, one)
        assert res.meta["one_pass"] == list(DETS)
        first = np.asarray(res.alarms.first_post)
        assert np.isfinite(first).any() and not np.isfinite(first).all(), d  # the test can tell alarms apart
    assert not np.array_equal(multi[0].peaks.peak_post, multi[2].peaks.peak_post)
    # resumed from the pass's chunk files: the same results, nothing simulated
    again = simulate_detectors(
        default_design, sc, opts, DETS, [THR[d] for d in DETS], calibration=CAL, chunk_dir=tmp_path / "chunks"
    )
    assert again[0].meta["chunks_resumed"] == 2 and again[0].meta["chunks_computed"] == 0
    for a, b in zip(again, multi):
        _same(a, b)


@pytest.mark.slow  # one more compiled loop (two detectors)
def test_a_subset_and_its_order_follow_the_request(default_design):
    sc = Scenario.from_dict(SC)
    opts = SimOptions(n=8, seed=1, chunk=8)
    two = simulate_detectors(
        default_design, sc, opts, ("cusum", "innovation"), [THR["cusum"], THR["innovation"]], calibration=CAL
    )
    for d, res in zip(("cusum", "innovation"), two):
        _same(res, simulate(default_design, sc, opts.replace(detector=d), thresholds=THR[d], calibration=CAL))
    one = simulate_detectors(default_design, sc, opts, ("gos",), [THR["gos"]])  # one detector: a plain run
    assert "one_pass" not in one[0].meta


def test_the_default_plan_is_the_single_detector_program(default_design):
    plan = make_plan(default_design, Scenario.from_dict(SC), SimOptions(n=4))
    assert plan.cfg.detectors == () and plan.config()["detectors"] == []
    multi, views = multi_plan(
        default_design, Scenario.from_dict(SC), SimOptions(n=4), DETS, [THR[d] for d in DETS], calibration=CAL
    )
    assert multi.cfg.detectors == (0, 1, 2) and multi.thresholds.shape == (3, 4, views[0].thresholds.shape[1])
    assert multi.params().detector.mu.shape == (3, 4)
    assert [v.cfg for v in views] == [
        plan.cfg
    ] * 3  # each detector's own run compiles the single-detector program


@pytest.mark.parametrize(
    "dets, thr, scen, match",
    [
        (("gos", "gos"), [[0.1] * 4] * 2, {}, "distinct"),
        (("gos", "cusum"), [[0.1] * 4], {}, "one per detector"),
        (("gos", "cusum"), [[0.1] * 4, np.ones((4, 3))], {}, "same width"),
        (("gos", "innovation"), [[0.1] * 4] * 2, {"reconfigure": "bank"}, "supervisor reads the GOS"),
    ],
)
def test_one_line_errors(default_design, dets, thr, scen, match):
    with pytest.raises(ConfigError, match=match):
        multi_plan(default_design, Scenario.from_dict(SC | scen), SimOptions(n=4), dets, thr, calibration=CAL)
