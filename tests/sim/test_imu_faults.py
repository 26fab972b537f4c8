"""Faults of the IMU (targets after the design's sensors, lpvjax.sim.faults): naming, the JAX loop against the
NumPy loop with every fault type on every channel, the fault signal they trace, and how the decisions read them."""

import numpy as np
import pandas as pd
import pytest
from design_stub import imu_design
from sim.test_reference import _compare

from lpvjax.errors import ConfigError
from lpvjax.evaluate.decisions.isolation import decision_arrays
from lpvjax.runtime import configure
from lpvjax.sim import simulate
from lpvjax.sim.faults import IMU_TARGETS, fault_targets, target_name
from lpvjax.sim.scenarios import Scenario

SENSORS = ["x", "y", "z", "psi"]
EVERY_TYPE = {"choice": ["bias", "drift", "stuck", "gain", "sinusoid", "intermittent"]}


def _faulted(sensor, **over):
    return Scenario.from_dict(
        {
            "horizon": 4.0,
            "eval_start": 1.0,
            "faults": [{"type": "bias", "sensor": sensor, "onset": 2.0, "magnitude": 0.3} | over],
        }
    )


def test_imu_channels_are_the_targets_after_the_sensors():
    targets = fault_targets(SENSORS, reads_imu=True)
    drawn = _faulted("imu.gz").realize(SENSORS, 0, 2, 1, targets)
    assert drawn["sensor"].tolist() == [[len(SENSORS) + 5]] * 2
    assert [target_name(k, SENSORS) for k in range(-1, len(targets))] == ["none"] + SENSORS + list(
        IMU_TARGETS
    )
    assert fault_targets(SENSORS, reads_imu=False) == SENSORS


def test_an_imu_fault_on_a_design_that_does_not_read_the_imu_is_a_one_line_error():
    with pytest.raises(ConfigError, match=r"'imu\.ax' is an IMU channel.*residuals = 'imu'") as e:
        _faulted("imu.ax").realize(SENSORS, 0, 1, 1, fault_targets(SENSORS, reads_imu=False))
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"no sensor 'imu\.bx'"):
        _faulted("imu.bx").realize(SENSORS, 0, 1, 1, fault_targets(SENSORS, reads_imu=True))


def test_every_residual_responds_to_an_imu_fault_and_no_sensor_isolation_is_right():
    """A flight whose only alarm is on r¬x: for a fault on x that alarm is outside the incidence column (not a
    detection), for a fault on the IMU it is a detection, and its isolation to a sensor is not correct."""
    p = len(SENSORS)
    table = pd.DataFrame(
        {"status": ["ok"] * 2, "fault_sensor": [0, p], "onset": [5.0, 5.0], "split": [5.0, 5.0]}
    )
    pre = np.full((2, p), np.inf)
    post = np.full((2, p), np.inf)
    post[:, 0] = 6.0  # r¬x alarms at 6 s
    inc = 1 - np.eye(p, dtype=int)
    d = decision_arrays(table, pre, post, inc)
    assert d["detected"].tolist() == [False, True]
    assert d["other_alarm"].tolist() == [True, False]
    assert d["isolated"][1] != p


@pytest.fixture(scope="module")
def design():
    configure()
    return imu_design()


@pytest.mark.slow
@pytest.mark.parametrize("attitude", ["gauss_markov", "mahony"])
def test_imu_faults_of_every_type_match_the_numpy_loop(design, attitude):
    """JAX vs NumPy to 1e-9 with faults of every type drawn on the IMU's six channels, with the assumed attitude
    error and with the attitude estimator (which reads the faulted gyro and accelerometer)."""
    imu = {"preset": "px4_sitl"} | ({"attitude": "mahony"} if attitude == "mahony" else {})
    sc = Scenario.from_dict(
        {
            "horizon": 4.0,
            "eval_start": 1.0,
            "imu": imu,
            "faults": [
                {
                    "type": EVERY_TYPE,
                    "sensor": {"choice": list(IMU_TARGETS)},
                    "onset": {"uniform": [1.5, 3.0]},
                    "magnitude": 0.3,
                    "duty": 0.4,
                    "frequency": 1.3,
                }
            ],
        }
    )
    thr = np.tile(np.logspace(-0.5, 2.0, 6), (4, 1))
    res = _compare(design, sc, n=4, seed=5, P=2, thresholds=thr)
    assert (res.table["fault_sensor"] >= len(SENSORS)).all()


@pytest.mark.slow
def test_an_imu_fault_traces_its_signal_and_moves_only_the_flight_it_is_in(design):
    """A 0.3 m/s² accelerometer bias on imu.az from 2 s: the traced fault signal is 0 before and 0.3 from the
    onset sample; the same flight without it has the same residuals until the onset and different ones after."""
    free = Scenario.from_dict({"horizon": 4.0, "eval_start": 1.0})
    a = simulate(design, _faulted("imu.az"), n=2, seed=7, traces=2)
    b = simulate(design, free, n=2, seed=7, traces=2)
    f = np.asarray(a.traces["f"])[:, :, 0]
    k_on = 200  # 2.0 s at the default 0.01 s step
    assert np.all(f[:, :k_on] == 0.0)
    np.testing.assert_allclose(f[:, k_on:], 0.3, rtol=1e-12)
    ra, rb = np.asarray(a.traces["r"]), np.asarray(b.traces["r"])
    np.testing.assert_allclose(ra[:, : k_on + 1], rb[:, : k_on + 1], rtol=1e-12, atol=1e-12)
    assert np.abs(ra[:, k_on + 2 :] - rb[:, k_on + 2 :]).max() > 1e-3
