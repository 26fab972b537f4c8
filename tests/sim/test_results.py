"""SimResult keeps named arrays; the on-disk layout is a flattening that reads back exactly."""

import numpy as np
import pandas as pd
import pytest
from design_stub import cached_stub

from lpvjax.sim import Scenario, load_result, simulate

SC = {
    "horizon": 3.0,
    "eval_start": 0.5,
    "faults": [{"type": "bias", "sensor": "y", "onset": 1.5, "magnitude": 0.4}],
}


@pytest.mark.slow
def test_named_arrays_flatten_and_round_trip(tmp_path):
    res = simulate(cached_stub(), Scenario.from_dict(SC), n=5, seed=2)
    p, J, t = res.p, res.thresholds.shape[1], len(res.tracked)
    assert all(np.shape(a) == (5, p) for a in res.peaks) and all(np.shape(a) == (5, p, J) for a in res.alarms)
    assert all(np.shape(a) == (5, t) for a in res.tracking)
    flat = res.flat_table()
    np.testing.assert_array_equal(flat["r1_ppeak_post"], res.peaks.ppeak_post[:, 1])
    np.testing.assert_array_equal(flat[f"track_{res.tracked[2]}_rmse_pre"], res.tracking.rmse_pre[:, 2])
    assert (res.table["split"] == 1.5).all()  # the fault's onset splits the windows
    back = load_result(res.save(tmp_path / "r"))
    pd.testing.assert_frame_equal(back.table, res.table)
    for a, b in zip((back.peaks, back.alarms, back.tracking), (res.peaks, res.alarms, res.tracking)):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(back.thresholds, res.thresholds)


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_subset_and_split_at_for_a_fault_free_flight():
    sc = Scenario.from_dict(SC | {"faults": [{"type": "none"}], "split_at": 1.5})
    res = simulate(cached_stub(), sc, n=4, seed=2)
    assert (res.table["split"] == 1.5).all() and (res.table["fault_sensor"] == -1).all()
    assert np.isfinite(res.peaks.ppeak_post).all() and np.isinf(res.table["onset"]).all()
    sub = res.subset(np.array([True, False, True, False]))
    assert sub.n == 2 and list(sub.table["realization"]) == [0, 2]
    np.testing.assert_array_equal(sub.alarms.first_pre, res.alarms.first_pre[[0, 2]])
    unsplit = simulate(cached_stub(), Scenario.from_dict(SC | {"faults": [{"type": "none"}]}), n=4, seed=2)
    assert np.isinf(unsplit.table["split"]).all() and np.isnan(unsplit.peaks.ppeak_post).all()
    # the same flights: the split only moves samples between the windows
    np.testing.assert_array_equal(np.fmax(res.peaks.ppeak_pre, res.peaks.ppeak_post), unsplit.peaks.ppeak_pre)


@pytest.mark.slow
def test_startup_transient_warns_only_for_the_papers_initial_estimate():
    import warnings

    from design_stub import real_design

    sc = {"horizon": 30.0, "eval_start": 10.0}  # the paper's transient is decaying at 10 s (paper-notes §21)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        paper = simulate(real_design(), Scenario.from_dict(sc | {"estimate_init": "fixed"}), n=24, seed=1)
        real = simulate(real_design(), Scenario.from_dict(sc), n=24, seed=1)
    assert "cluster at the start of the evaluation window" in paper.meta.get("startup_warning", "")
    assert "startup_warning" not in real.meta
    assert sum("cluster at the start" in str(x.message) for x in w) == 1
    t = paper.peaks.tpeak_pre
    assert np.all((t >= 10.0) & (t < 30.0))


def test_startup_message_names_the_residual_as_the_report_does_and_gives_advice_that_applies():
    # the message names the residual as the report does (r¬psi, not r3) and does not tell a run already at
    # estimate_init = 'measured' to set estimate_init = 'measured'
    from lpvjax.sim.startup import startup_message

    hits = np.array([0, 1, 2, 70])
    measured = startup_message(96, hits, Scenario.from_dict({}), ["x", "y", "z", "psi"])
    assert "r¬psi's peaks" in measured and "r3" not in measured
    assert (
        "estimate_init = 'measured')" not in measured and "already starts from the measurements" in measured
    )
    fixed = startup_message(96, hits, Scenario.from_dict({"estimate_init": "fixed"}), ["x", "y", "z", "psi"])
    assert "(estimate_init = 'measured')" in fixed
    innov = startup_message(96, hits, Scenario.from_dict({}), ["x", "y", "z", "psi"], "innovation")
    assert "the innovation of psi's peaks" in innov and "r¬" not in innov
