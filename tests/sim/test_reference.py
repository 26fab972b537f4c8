"""The JAX batch against the plain NumPy loop of lpvjax.sim.reference (float64, 1e-9)."""

import numpy as np
import pytest
from design_stub import cached_stub, real_design

from lpvjax.sim import simulate
from lpvjax.sim.reference import reference_run
from lpvjax.sim.results import ALARM_FILE_KEYS
from lpvjax.sim.scenarios import PAPER_REFERENCE, Scenario
from lpvjax.sim.uncertainty import PLANT_FIELDS

ALARM_FIELD = {v: k for k, v in ALARM_FILE_KEYS.items()}

TOL = 1e-9

MIXED = {
    "horizon": 5.0,
    "eval_start": 1.0,
    "reference": {"x": [[0.0, 0.2], [2.0, 0.6]], "psi": [[0.0, 1.2217], [3.0, 0.9]]},
    "faults": [
        {
            "type": {"choice": ["bias", "drift", "sinusoid", "stuck", "gain", "intermittent"]},
            "sensor": "any",
            "onset": {"uniform": [1.5, 3.0]},
            "end": {"uniform": [3.5, 4.5]},
            "magnitude": 0.2,
            "frequency": 1.3,
            "duty": 0.4,
        },
        {"type": "stuck", "sensor": "x", "onset": 2.5},
    ],
}


def _compare(design, sc, n, seed, P, detector="gos", calibration=None, thresholds=None):
    res = simulate(
        design,
        sc,
        n=n,
        seed=seed,
        traces=n,
        persistence=P,
        detector=detector,
        calibration=calibration,
        thresholds=thresholds,
    )
    thr = res.thresholds
    tab = res.flat_table()
    tracked = res.meta["tracked"]
    sensors = res.meta["sensors"]
    for i in range(n):
        ref = reference_run(
            design, sc, i, seed, thr, P, keep_traces=True, detector=detector, calibration=calibration
        )
        for c, col in enumerate(("cal_rmean", "cal_rsq", "cal_isq")):  # the calibration moments
            np.testing.assert_allclose(
                [tab.iloc[i][f"{col}_{s}"] for s in sensors], ref["moments"][c], rtol=1e-9
            )
        if sc.plant:
            np.testing.assert_array_equal([tab.iloc[i][f"plant_{f}"] for f in PLANT_FIELDS], ref["plant"])
        scale = lambda a: max(1.0, float(np.max(np.abs(a))))  # noqa: E731
        for key in ("x", "y", "u", "r"):
            err = np.max(np.abs(res.traces[key][i] - ref[key]))
            assert err <= TOL * scale(ref[key]), (i, key, err)
        row = tab.iloc[i]
        assert row["status"] == ref["status"]
        for k in range(thr.shape[0]):
            for w, rw in (
                ("peak_pre",) * 2,
                ("peak_post",) * 2,
                ("ppeak_pre",) * 2,
                ("ppeak_post",) * 2,
                ("early", "peak_early"),
            ):
                a, b = row[f"r{k}_{w}"], ref[rw][k]
                assert (np.isnan(a) and np.isnan(b)) or abs(a - b) <= TOL * max(1.0, abs(b)), (i, k, w, a, b)
        for j, s in enumerate(tracked):
            for w in ("rmse_pre", "rmse_post", "peak_pre", "peak_post"):
                a, b = row[f"track_{s}_{w}"], ref[f"track_{w}"][j]
                assert (np.isnan(a) and np.isnan(b)) or abs(a - b) <= TOL * max(1.0, abs(b)), (i, s, w, a, b)
        for key in ("first_alarm_pre", "first_alarm_post", "alarm_time_pre"):
            a, b = getattr(res.alarms, ALARM_FIELD[key])[i], ref[key]
            np.testing.assert_array_equal(np.isinf(a), np.isinf(b))
            fin = np.isfinite(b)
            np.testing.assert_allclose(a[fin], b[fin], atol=1e-9)
        # some alarms are raised and some are not: the comparison is not vacuous
        assert np.isfinite(ref["first_alarm_post"]).any() and np.isinf(ref["first_alarm_post"]).any()
        # the alarm-anchored onset response (k_early samples from each column's first alarm)
        a, b = res.alarms.early[i], ref["early_alarm"]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a[np.isfinite(b)], b[np.isfinite(b)], rtol=TOL, atol=TOL)
        # a column has a window iff it alarmed after the evaluation start (not vacuous: some columns did)
        never = np.isinf(np.minimum(ref["first_alarm_pre"].min(axis=0), ref["first_alarm_post"].min(axis=0)))
        np.testing.assert_array_equal(np.isnan(b), np.broadcast_to(never, b.shape))
        assert np.isfinite(b).any()
    return res


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_lmi_design_matches_numpy_reference():
    res = _compare(real_design(), Scenario.from_dict(MIXED), n=3, seed=4, P=3)
    assert (res.table["status"] == "ok").all()


@pytest.mark.slow
def test_stub_design_true_feedback_saturation_noise_hold_match_reference():
    # a different design (Riccati gains, 4 vertices) and the optional paths of the step
    sc = Scenario.from_dict(
        MIXED
        | {
            "state_feedback": "true",
            "disturbance": {"hold_steps": 3, "noise_std": 0.02},
            "saturation": {"u1": [0.0, 9.0], "u2": [-2.0, 2.0], "u3": [-2.0, 2.0]},
        }
    )
    from design_stub import stub_design

    _compare(stub_design(psi_vertices=(-1.8, -0.6, 0.6, 1.8)), sc, n=2, seed=11, P=1)


UNCERTAIN = MIXED | {
    "plant": {
        "mass": {"relative": 0.2},
        "Ix": {"lognormal": [1.241, 0.1]},
        "Iz": {"normal": [1.241, 0.05]},
        "arm": {"uniform": [0.28, 0.32]},
        "k_thrust": {"uniform": [0.95, 1.05]},
        "k_torque": 0.9,
        "drag": {"uniform": [0.0, 0.2]},
    },
    "disturbance": {
        "noise_std": {"x": 0.01, "psi": 0.005},
        "walk_std": {"y": 0.02, "z": 0.01},
        "gust": {"std": [0.3, 0.2, 0.1], "tau": 0.5},
    },
}


@pytest.mark.slow
@pytest.mark.parametrize("detector", ["gos", "innovation", "cusum"])
def test_uncertain_plant_gust_walk_and_baseline_detectors_match_reference(detector):
    """Per-flight plant parameters, per-sensor white noise, random walk, gust, and the baseline statistics,
    written again in the NumPy loop from their equations."""
    cal = {
        "r_mean": [0.1, 0.05, 0.1, 0.1],
        "r_std": [0.05, 0.02, 0.05, 0.05],
        "innov_rms": [0.07, 0.25, 0.17, 0.1],
    }
    thr = {
        "gos": None,
        "innovation": np.array([2.0, 3.0, 3.0, 2.0]),
        "cusum": np.array([1000.0, 5000.0, 200.0, 3000.0]),
    }
    res = _compare(
        real_design(),
        Scenario.from_dict(UNCERTAIN),
        n=2,
        seed=5,
        P=2,
        detector=detector,
        calibration=cal,
        thresholds=thr[detector],
    )
    assert res.table["plant_mass"].nunique() == 2 and (res.table["plant_k_torque"] == 0.9).all()


@pytest.mark.slow
@pytest.mark.parametrize(
    "extra",
    [
        {"disturbance": {"on": "sensors"}, "input_rotation": "measured"},
        {"disturbance": {"on": "dynamics"}, "input_rotation": "true", "estimate_init": "fixed"},
    ],
)
def test_loop_variants_match_reference(extra):
    """The attribution study's loop variants (where d enters, the yaw of the input rotation, x_hat(0))."""
    _compare(cached_stub(), Scenario.from_dict(MIXED | extra), n=2, seed=5, P=2)


@pytest.mark.slow
def test_linear_plant_residuals_decoupled_from_the_omitted_sensor():
    """On the design's own LPV model, a fault on sensor k leaves residual k (the member without it) unchanged,
    up to the Euler-vs-RK4 discretization defect; every other residual reacts."""
    design = real_design()
    base = {"horizon": 6.0, "eval_start": 1.0, "reference": PAPER_REFERENCE}
    thr = np.tile(np.logspace(-3, 1, 8), (4, 1))
    free = reference_run(design, Scenario.from_dict(base), 0, 2, thr, 1, keep_traces=True, plant="linear")
    for sensor, fault in (
        (2, {"type": "sinusoid", "sensor": "z", "onset": 2.0, "magnitude": 0.5, "frequency": 0.5}),
        (1, {"type": "bias", "sensor": "y", "onset": 2.0, "magnitude": 0.5}),
    ):
        f = reference_run(
            design,
            Scenario.from_dict(base | {"faults": [fault]}),
            0,
            2,
            thr,
            1,
            keep_traces=True,
            plant="linear",
        )
        dr = np.abs(f["r"] - free["r"]).max(axis=0)
        others = np.delete(dr, sensor)
        assert others.min() > 0.05, dr
        assert dr[sensor] < 0.1 * others.min(), dr


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["blocks"])
def test_layouts_agree(layout):
    sc = Scenario.from_dict(MIXED)
    d = cached_stub()
    a = simulate(d, sc, n=4, seed=1)
    b = simulate(d, sc, n=4, seed=1, layout=layout)
    cols = [c for c in a.table.columns if a.table[c].dtype.kind == "f"]
    np.testing.assert_allclose(a.table[cols].to_numpy(), b.table[cols].to_numpy(), rtol=1e-11, atol=1e-12)


@pytest.mark.slow
def test_bench_numpy_batch_matches_jax_without_disturbance():
    """The NumPy batch timed by `lpvjax bench` runs the same closed loop (its disturbance draw differs, so a = 0)."""
    from lpvjax.bench.batch import numpy_batch
    from lpvjax.sim import SimOptions
    from lpvjax.sim.driver import make_plan, run_chunk
    from lpvjax.sim.scenarios import load_scenario

    plan = make_plan(
        real_design(),
        load_scenario("fault-free").replace(
            horizon=4.0, eval_start=1.0, amplitude=0.0, estimate_init="fixed"
        ),  # a start-up transient to compare
        SimOptions(n=4, seed=0, chunk=4),
    )
    j = run_chunk(plan, 0, 4)
    nb = numpy_batch(plan, 4)
    np.testing.assert_allclose(j["peaks_peak_pre"], nb["pk"][0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(j["peaks_ppeak_pre"], nb["pk"][2], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(j["alarms_time_pre"], nb["alarm_time_pre"], atol=1e-9)
    assert np.isfinite(nb["first_alarm_pre"]).any()
