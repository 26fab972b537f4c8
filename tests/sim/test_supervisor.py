"""The on-line supervisor (lpvjax.sim.blocks.supervisor): its GLR against the offline rule, the JAX batch against the
NumPy loop, bit-identity before the first alarm, the bias estimate, and its errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from design_stub import real_design

from lpvjax.design.directions import fault_directions
from lpvjax.errors import ConfigError
from lpvjax.evaluate.decisions.rules import directional_rule
from lpvjax.sim import simulate
from lpvjax.sim.blocks.supervisor import directional_choice
from lpvjax.sim.reference import reference_run
from lpvjax.sim.scenarios import Scenario

TOL = 1e-9
# operating thresholds and onset statistics of the order the default loop tunes (the values only need to make
# the supervisor act: every comparison below is against an independent computation on the same inputs)
THR = np.array([0.35, 0.2, 0.35, 0.35])
NOISE = (np.array([0.1, 0.05, 0.1, 0.1]), np.array([0.03, 0.02, 0.03, 0.03]))
BASE = {"horizon": 7.0, "eval_start": 2.0}


def _scenario(mode: str, sensor: str = "x", magnitude: float = 1.0, onset: float = 4.0) -> Scenario:
    return Scenario.from_dict(
        BASE
        | {
            "reconfigure": mode,
            "faults": [{"type": "bias", "sensor": sensor, "onset": onset, "magnitude": magnitude}],
        }
    )


def test_directional_choice_matches_the_offline_rule():
    V = fault_directions(real_design().arrays)
    rng = np.random.default_rng(0)
    mu, sd = NOISE
    # onset responses: fault directions with random amplitudes plus noise, and pure noise
    j = rng.integers(0, 4, 400)
    early = mu + sd * rng.standard_normal((400, 4)) + V[:, j].T * rng.uniform(0, 3, (400, 1))
    got = np.asarray(
        jax.vmap(lambda e: directional_choice(e, jnp.asarray(V), jnp.asarray(mu), jnp.asarray(sd)))(
            jnp.asarray(early)
        )
    )
    want, _ = directional_rule(early, np.ones(400, bool), V, mu, sd)
    np.testing.assert_array_equal(got, want)
    assert len(np.unique(got)) == 4  # every sensor is chosen somewhere: not vacuous


@pytest.mark.slow
@pytest.mark.parametrize("mode,sensor", [("accommodate", "x"), ("bank", "z"), ("accommodate", "psi")])
def test_supervisor_matches_numpy_reference(mode, sensor):
    design = real_design()
    sc = _scenario(mode, sensor, 0.8 if sensor != "psi" else 0.5)
    n = 2
    res = simulate(design, sc, n=n, seed=3, traces=n, thresholds=THR, onset_noise=NOISE)
    tab = res.table
    for i in range(n):
        ref = reference_run(design, sc, i, 3, res.thresholds, 1, keep_traces=True, onset_noise=NOISE)
        for key in ("x", "y", "u", "r"):
            a, b = res.traces[key][i], ref[key]
            assert np.max(np.abs(a - b)) <= TOL * max(1.0, float(np.max(np.abs(b)))), (i, key)
        row = tab.iloc[i]
        assert row["online_isolated"] == ref["online_isolated"]
        assert row["online_decisions"] == ref["online_decisions"] == 1
        for col in ("online_alarm", "online_decided", "tilt_peak_pre", "tilt_peak_post"):
            assert abs(row[col] - ref[col]) <= TOL, (i, col, row[col], ref[col])
        corr = np.array([row[f"online_correction_{s}"] for s in res.meta["sensors"]])
        np.testing.assert_allclose(corr, ref["online_correction"], atol=TOL)
        modes = res.traces["mode"][i]
        k_alarm = int(np.argmax(modes > 0))
        # nominal, then k_early samples holding the prediction, then the decided mode to the end
        assert (modes[:k_alarm] == 0).all() and (modes[k_alarm : k_alarm + 9] == 1).all()
        assert (modes[k_alarm + 9 :] == (3 if mode == "accommodate" else 2)).all()


@pytest.mark.slow
def test_loop_is_bit_identical_to_the_one_without_supervisor_until_the_first_alarm():
    design = real_design()
    off = simulate(design, _scenario("off"), n=2, seed=1, traces=2, thresholds=THR)
    on = simulate(design, _scenario("accommodate"), n=2, seed=1, traces=2, thresholds=THR, onset_noise=NOISE)
    for i in range(2):
        k = int(np.argmax(on.traces["mode"][i] > 0))  # the alarm's sample
        assert k > 0
        for key in ("x", "y", "r"):  # what the loop measured up to and at the alarm
            np.testing.assert_array_equal(on.traces[key][i][: k + 1], off.traces[key][i][: k + 1])
        np.testing.assert_array_equal(on.traces["u"][i][:k], off.traces["u"][i][:k])
        # at the alarm's sample the controller already reads the prediction: the kick is not applied
        assert np.max(np.abs(on.traces["u"][i][k] - off.traces["u"][i][k])) > 0
    # thresholds no residual reaches: the supervisor never acts and the whole flight is the same
    high = THR * 1e6
    a = simulate(design, _scenario("off"), n=2, seed=1, thresholds=high).flat_table()
    b = simulate(
        design, _scenario("accommodate"), n=2, seed=1, thresholds=high, onset_noise=NOISE
    ).flat_table()
    assert (b["online_decisions"] == 0).all() and np.isinf(b["online_alarm"]).all()
    cols = [c for c in a.columns if a[c].dtype.kind == "f"]
    np.testing.assert_array_equal(a[cols].to_numpy(), b[cols].to_numpy())


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_accommodation_estimates_the_bias_and_removes_the_tracking_error():
    design = real_design()
    off = simulate(design, _scenario("off", "x", 1.0), n=2, seed=2, thresholds=THR)
    acc = simulate(design, _scenario("accommodate", "x", 1.0), n=2, seed=2, thresholds=THR, onset_noise=NOISE)
    t = acc.table
    assert (t["online_isolated"] == 0).all()
    # the window mean of y_x - x_dr[x]: the sensor disturbance D_d d is at most 0.2 * 0.5 m per sample
    assert np.all(np.abs(t["online_correction_x"] - 1.0) < 0.2), t["online_correction_x"]
    for s in ("y", "z", "psi"):
        assert (t[f"online_correction_{s}"] == 0).all()
    # without it the vehicle holds a true position error equal to the bias (paper-notes §19)
    x_off = off.tracking.rmse_post[:, 0]
    x_acc = acc.tracking.rmse_post[:, 0]
    assert np.all(x_acc < 0.5 * x_off), (x_acc, x_off)
    assert np.all(acc.table["tilt_peak_post"] < off.table["tilt_peak_post"])


def test_reconfiguration_needs_thresholds_and_onset_statistics():
    design = real_design()
    with pytest.raises(ConfigError, match="onset statistics"):
        simulate(design, _scenario("bank"), n=1, seed=0, thresholds=THR)
    with pytest.raises(ConfigError, match="std > 0"):
        simulate(design, _scenario("bank"), n=1, seed=0, thresholds=THR, onset_noise=(NOISE[0], 0 * NOISE[1]))
    with pytest.raises(ConfigError, match="reconfigure must be one of"):
        Scenario.from_dict(BASE | {"reconfigure": "switch"})
    with pytest.raises(ConfigError, match="state_feedback = 'estimated'"):
        Scenario.from_dict(BASE | {"reconfigure": "bank", "state_feedback": "true"})


# whitened IMU-driven residuals (chi-like, fault-free peaks ~2.5) and their onset statistics
THR_IMU = np.array([3.5, 3.4, 3.6, 2.8])
NOISE_IMU = (np.array([1.5, 1.5, 1.5, 1.3]), np.array([0.6, 0.6, 0.6, 0.5]))


@pytest.mark.slow
@pytest.mark.parametrize("sensor,fault", [("x", "stuck"), ("psi", "bias")])
def test_replacement_matches_numpy_reference_and_cuts_the_sensor_out(sensor, fault):
    """reconfigure = "replace": JAX vs the NumPy loop to 1e-9; while the alarm is held the loop reads every
    sensor's kinematic prediction, after the decision the isolated sensor's (``y_loop + nu`` is then the sensor's
    own reading: for a stuck sensor its frozen value, while the prediction the loop reads moves)."""
    from design_stub import imu_design

    design = imu_design()
    sc = Scenario.from_dict(
        BASE
        | {
            "reconfigure": "replace",
            "faults": [{"type": fault, "sensor": sensor, "onset": 4.0, "magnitude": 0.5}],
        }
    )
    n = 2
    res = simulate(design, sc, n=n, seed=3, traces=n, thresholds=THR_IMU, onset_noise=NOISE_IMU)
    j = res.meta["sensors"].index(sensor)
    for i in range(n):
        ref = reference_run(design, sc, i, 3, res.thresholds, 1, keep_traces=True, onset_noise=NOISE_IMU)
        for key in ("x", "y", "u", "r"):
            a, b = res.traces[key][i], ref[key]
            assert np.max(np.abs(a - b)) <= TOL * max(1.0, float(np.max(np.abs(b)))), (i, key)
        row = res.table.iloc[i]
        assert row["online_isolated"] == ref["online_isolated"] == j
        modes = res.traces["mode"][i]
        k_al, k_dec = int(np.argmax(modes > 0)), int(np.argmax(modes == 3))
        assert 400 <= k_al < k_dec and (modes[k_al + 1 : k_dec] == 1).all() and (modes[k_dec:] == 3).all()
        y, nu = res.traces["y"][i], res.traces["nu"][i]
        if fault == "stuck":
            np.testing.assert_allclose((y + nu)[k_dec + 1 :, j], y[399, j], rtol=0, atol=1e-12)
            assert np.ptp(y[k_dec + 1 :, j]) > 1e-3
        assert row["status"] == "ok"


def test_replacement_needs_imu_driven_residuals():
    sc = Scenario.from_dict(
        BASE | {"reconfigure": "replace", "faults": [{"type": "stuck", "sensor": "x", "onset": 4.0}]}
    )
    with pytest.raises(ConfigError, match="replace.*residuals 'imu'"):
        simulate(real_design(), sc, n=1, seed=0, thresholds=THR, onset_noise=NOISE)
