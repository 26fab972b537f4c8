"""The IMU-driven kinematic residual generator in the loop (lpvjax.sim.blocks.imu, .kinematic): the JAX batch
against the NumPy loop, and what it is for -- residuals that a mass error, a thrust decay and the wind leave alone."""

import numpy as np
import pytest
from design_stub import imu_design
from sim.test_reference import MIXED, _compare

from lpvjax.sim import simulate
from lpvjax.sim.scenarios import Scenario

EVENTS = MIXED | {
    "plant": {"mass": {"relative": 0.2}, "k_thrust": {"uniform": [0.9, 1.1]}},
    "disturbance": {
        "thrust_decay": 0.01,
        "mass_step": {"time": 2.0, "delta": 0.2},
        "wind": {"preset": "light", "altitude": 10.0, "mean_speed": {"uniform": [0.0, 5.0]}},
    },
    "imu": {"preset": "px4_sitl", "tilt_std": 0.01, "tilt_tau": 5.0},
}


@pytest.fixture(scope="module")
def design():
    return imu_design()


@pytest.mark.slow
def test_imu_residuals_events_and_wind_match_reference(design):
    """IMU errors, attitude error, kinematic filters, mass step, thrust decay, wind: JAX vs NumPy to 1e-9."""
    thr = np.tile(np.logspace(0.3, 2.5, 6), (4, 1))  # whitened residuals: some columns alarm, some do not
    res = _compare(design, Scenario.from_dict(EVENTS), n=2, seed=3, P=2, thresholds=thr)
    assert res.meta["residuals"] == "imu"


@pytest.mark.slow
def test_imu_residuals_ignore_mass_thrust_and_wind(design):
    """Same flights (common random numbers): a +-20 % mass, a +-10 % thrust coefficient and light Dryden wind
    change the paper bank's residual peaks a lot and the kinematic residuals' by a few per cent at most."""
    base = {"horizon": 20.0, "eval_start": 5.0}
    cases = {
        "nominal": {},
        "mass": {"plant": {"mass": {"relative": 0.2}, "k_thrust": {"relative": 0.1}}},
        "wind": {"disturbance": {"wind": {"preset": "light", "altitude": 10.0, "mean_speed": 5.0}}},
    }
    peaks = {}
    for name, extra in cases.items():
        res = simulate(design, Scenario.from_dict(base | extra), n=6, seed=2)
        peaks[name] = res.flat_table()[[f"r{k}_peak_pre" for k in range(4)]].to_numpy()
    for name in ("mass", "wind"):
        rel = np.abs(peaks[name] - peaks["nominal"]) / peaks["nominal"]
        assert rel.max() < 0.1, (name, rel.max())
