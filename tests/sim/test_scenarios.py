"""Built-in scenarios, TOML scenario files, random draws and validation."""

import math

import numpy as np
import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim.faults import FAULT_CODE
from lpvjax.sim.scenarios import BUILTIN, PAPER_X0, Scenario, load_scenario

SENSORS = ["x", "y", "z", "psi"]


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_builtins_load_and_round_trip(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.description
    again = Scenario.from_dict(sc.to_dict())
    assert again.to_dict() == sc.to_dict()
    drawn = sc.realize(SENSORS, 0, 8, seed=1)
    assert drawn["type"].shape == (8, len(sc.faults))
    assert drawn["x0"].shape == (8, 12)


def test_paper_faulty_is_the_papers_scenario():
    sc = load_scenario("paper-faulty")
    d = sc.realize(SENSORS, 0, 1, seed=0)
    slots = {int(s): i for i, s in enumerate(d["sensor"][0])}
    assert set(slots) == {1, 2}  # sensor 2 = y (index 1), sensor 3 = z (index 2)
    b, s = slots[1], slots[2]
    assert d["type"][0, b] == FAULT_CODE["bias"] and d["onset"][0, b] == 45.0 and math.isinf(d["end"][0, b])
    assert d["type"][0, s] == FAULT_CODE["sinusoid"] and (d["onset"][0, s], d["end"][0, s]) == (12.0, 26.0)
    assert sc.x0 == PAPER_X0 and sc.xhat0[:3] == (0.2, 0.3, 0.0)
    assert (sc.horizon, sc.dt, sc.eval_start) == (60.0, 0.01, 10.0)


def test_toml_file(tmp_path):
    text = """
name = "mine"
horizon = 30.0
dt = 0.02
eval_start = 5.0
state_feedback = "true"
[initial]
x0_spread = [0.1, 0.1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
[disturbance]
amplitude = 0.25
hold_steps = 5
noise_std = 0.01
[reference]
x = [[0.0, 0.0], [10.0, 1.0]]
psi = 0.3
[saturation]
u1 = [0.0, 20.0]
[[faults]]
type = "drift"
sensor = "psi"
onset = { uniform = [6.0, 20.0] }
end = inf
magnitude = { loguniform = [0.01, 0.1] }
[[faults]]
type = { choice = ["bias", "sinusoid"] }
sensor = 0
onset = 25.0
magnitude = { bias = 0.5, sinusoid = { uniform = [0.1, 0.2] } }
frequency = 2.0
"""
    f = tmp_path / "mine.toml"
    f.write_text(text)
    sc = load_scenario(str(f))
    assert (sc.name, sc.horizon, sc.dt, sc.eval_start, sc.state_feedback) == ("mine", 30.0, 0.02, 5.0, "true")
    assert (sc.amplitude, sc.hold_steps, sc.noise_std) == (0.25, 5, 0.01)
    lo, hi = sc.saturation_bounds()
    assert lo[0] == 0.0 and hi[0] == 20.0 and np.isinf(hi[1])
    d = sc.realize(SENSORS, 0, 400, seed=3)
    assert np.all(d["sensor"][:, 0] == 3) and np.all(d["sensor"][:, 1] == 0)
    assert np.all((d["onset"][:, 0] >= 6.0) & (d["onset"][:, 0] <= 20.0))
    assert np.all((d["magnitude"][:, 0] >= 0.01) & (d["magnitude"][:, 0] <= 0.1))
    is_bias = d["type"][:, 1] == FAULT_CODE["bias"]
    assert 0.35 < is_bias.mean() < 0.65
    assert np.all(d["magnitude"][is_bias, 1] == 0.5)
    sin_m = d["magnitude"][~is_bias, 1]
    assert np.all((sin_m >= 0.1) & (sin_m <= 0.2))
    assert np.all(np.abs(d["x0"][:, 0] - 0.2) <= 0.1) and d["x0"][:, 0].std() > 0.03
    np.testing.assert_array_equal(d["x0"][:, 3], PAPER_X0[3])
    w = sc.reference_at(np.array([0.0, 9.99, 10.0, 20.0]), SENSORS)
    np.testing.assert_allclose(w[:, 0], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(w[:, 3], 0.3)
    np.testing.assert_allclose(w[:, 1], PAPER_X0[1])  # untracked in the file: holds x(0)


@pytest.mark.slow
def test_draws_are_independent_of_chunking():
    sc = load_scenario("random")
    a = sc.realize(SENSORS, 0, 20, seed=9)
    b = sc.realize(SENSORS, 7, 13, seed=9)
    for k in a:
        np.testing.assert_array_equal(a[k][7:], b[k])
    c = sc.realize(SENSORS, 0, 20, seed=10)
    assert not np.array_equal(a["onset"], c["onset"])
    # every sensor and every fault type of the random scenario occurs
    big = sc.realize(SENSORS, 0, 600, seed=1)
    assert set(np.unique(big["sensor"])) == {0, 1, 2, 3}
    assert len(np.unique(big["type"])) == 6


@pytest.mark.parametrize(
    "d, field",
    [
        ({"dt": 0.007}, "dt"),
        ({"horizon": -1.0}, "horizon"),
        ({"eval_start": 70.0}, "eval_start"),
        ({"state_feedback": "magic"}, "state_feedback"),
        ({"disturbance": {"amplitude": -0.1}}, "amplitude"),
        ({"disturbance": {"hold_steps": 0}}, "hold_steps"),
        ({"disturbance": {"colour": "red"}}, "disturbance"),
        ({"bogus": 1}, "unknown keys"),
        ({"initial": {"x0": [0.0] * 11}}, "x0"),
        ({"reference": {"x": [[5.0, 1.0], [2.0, 0.0]]}}, "reference.x"),
        ({"saturation": {"u9": [0, 1]}}, "saturation"),
        ({"faults": [{"type": "bias", "sensor": "y"}]}, r"faults\[0\]\.onset"),
        ({"faults": [{"type": "wobble", "sensor": "y", "onset": 20.0}]}, r"faults\[0\]\.type"),
        (
            {"faults": [{"type": "bias", "sensor": "y", "onset": {"uniform": [30.0, 20.0]}}]},
            r"faults\[0\]\.onset",
        ),
        ({"faults": [{"type": "bias", "sensor": "y", "onset": 20.0, "size": 1}]}, r"faults\[0\]"),
    ],
)
def test_invalid_scenarios_name_the_field(d, field):
    with pytest.raises(ConfigError, match=field):
        Scenario.from_dict(d)


@pytest.mark.parametrize(
    "fault, field",
    [
        ({"type": "bias", "sensor": "theta", "onset": 20.0}, "sensor"),
        ({"type": "bias", "sensor": 7, "onset": 20.0}, "sensor"),
        ({"type": "bias", "sensor": "y", "onset": 61.0}, "onset"),
        (
            {"type": "sinusoid", "sensor": "y", "onset": 20.0, "magnitude": -0.5, "frequency": 1.0},
            "magnitude",
        ),
    ],
)
def test_design_dependent_errors(fault, field):
    sc = Scenario.from_dict({"faults": [fault]})
    with pytest.raises(ConfigError, match=rf"faults\[0\]\.{field}"):
        sc.realize(SENSORS, 0, 4, seed=0)


def test_reference_on_untracked_output_and_unknown_name():
    sc = Scenario.from_dict({"reference": {"theta": 0.1}})
    with pytest.raises(ConfigError, match="reference.theta"):
        sc.reference_table(SENSORS)
    with pytest.raises(ConfigError, match="unknown scenario"):
        load_scenario("no-such-scenario")
    with pytest.raises(ConfigError, match="not found"):
        load_scenario("/nonexistent/file.toml")


def test_events_and_imu_table_round_trip_and_bad_values_are_one_line_errors():
    """``[disturbance] thrust_decay``, ``mass_step`` and the ``[imu]`` table survive to_dict/from_dict;
    a wrong value names its field."""
    import pytest as _pt

    from lpvjax.errors import ConfigError
    from lpvjax.sim.scenarios import Scenario as _S

    d = {
        "disturbance": {"thrust_decay": 0.002, "mass_step": {"time": 30.0, "delta": 0.2}},
        "imu": {"preset": "px4_sitl", "accel_noise": [1e-3, 2e-3, 3e-3], "tilt_std": 0.01},
    }
    sc = _S.from_dict(d)
    assert sc.thrust_decay == 0.002 and sc.mass_step == (30.0, 0.2)
    assert dict(sc.imu)["accel_noise"] == (1e-3, 2e-3, 3e-3) and dict(sc.imu)["tilt_tau"] == 30.0
    assert _S.from_dict(sc.to_dict()) == sc
    assert (
        "imu" not in _S.from_dict({}).to_dict()
        and "thrust_decay" not in _S.from_dict({}).to_dict()["disturbance"]
    )
    with _pt.raises(ConfigError, match=r"scenario.imu.tilt_tau must be a finite number > 0"):
        _S.from_dict({"imu": {"tilt_tau": 0.0}})
    with _pt.raises(ConfigError, match=r"scenario.imu: unknown keys \['gyro'\]"):
        _S.from_dict({"imu": {"gyro": 1.0}})
    with _pt.raises(ConfigError, match=r"scenario.disturbance: unknown keys \['mass'\]"):
        _S.from_dict({"disturbance": {"mass": 1.0}})
