"""Plant-parameter draws and the noise models of lpvjax.sim.uncertainty (closed forms, fixed seeds)."""

import math
import re

import numpy as np
import pytest

from lpvjax.design.model import QuadrotorParams
from lpvjax.errors import ConfigError
from lpvjax.sim.rng import gust_sequence, walk_sequence
from lpvjax.sim.scenarios import Scenario
from lpvjax.sim.uncertainty import (
    PLANT_FIELDS,
    draw_plant,
    gust_coefficients,
    nominal_plant,
    parse_gust,
    parse_plant,
    plant_to_obj,
    sensor_levels,
)

NOM = QuadrotorParams()


def test_plant_round_trip_and_nominal_fields():
    obj = {
        "mass": {"uniform": [0.63, 0.77]},
        "Ix": {"normal": [1.241, 0.05]},
        "arm": {"lognormal": [0.3, 0.1]},
        "Iz": {"relative": 0.1},
        "drag": 0.05,
    }
    spec = parse_plant(obj)
    assert plant_to_obj(spec) == obj
    v = draw_plant(spec, NOM, seed=3, start=0, n=50)
    assert v.shape == (50, len(PLANT_FIELDS))
    j = PLANT_FIELDS.index
    np.testing.assert_array_equal(v[:, j("Iy")], NOM.Iy)  # not listed: nominal
    np.testing.assert_array_equal(v[:, j("k_thrust")], 1.0)
    np.testing.assert_array_equal(v[:, j("drag")], 0.05)
    assert (v[:, j("mass")] >= 0.63).all() and (v[:, j("mass")] <= 0.77).all()
    assert (np.abs(v[:, j("Iz")] / NOM.Iz - 1) <= 0.1).all()
    np.testing.assert_array_equal(draw_plant((), NOM, 0, 0, 3), np.repeat(nominal_plant(NOM)[None], 3, 0))


def test_plant_draws_do_not_depend_on_chunking():
    spec = parse_plant({"mass": {"normal": [0.7, 0.03]}, "k_torque": {"uniform": [0.8, 1.2]}})
    whole = draw_plant(spec, NOM, seed=9, start=0, n=20)
    np.testing.assert_array_equal(whole[7:20], draw_plant(spec, NOM, seed=9, start=7, n=13))
    assert not np.array_equal(whole, draw_plant(spec, NOM, seed=10, start=0, n=20))


def test_plant_distribution_moments():
    n = 4000
    spec = parse_plant(
        {"mass": {"normal": [0.7, 0.035]}, "Ix": {"lognormal": [1.241, 0.2]}, "arm": {"uniform": [0.2, 0.4]}}
    )
    v = draw_plant(spec, NOM, seed=1, start=0, n=n)
    m = v[:, 0]
    assert abs(m.mean() - 0.7) < 4 * 0.035 / math.sqrt(n)
    assert abs(m.std() / 0.035 - 1) < 0.05
    lx = np.log(v[:, 1])
    assert abs(np.median(v[:, 1]) / 1.241 - 1) < 0.02 and abs(lx.std() / 0.2 - 1) < 0.05
    a = v[:, PLANT_FIELDS.index("arm")]
    assert abs(a.mean() - 0.3) < 4 * (0.2 / math.sqrt(12)) / math.sqrt(n)


@pytest.mark.parametrize(
    "obj, msg",
    [
        ({"massa": 0.7}, "unknown parameter 'massa'"),
        ({"mass": {"normal": [0.7, 0.2]}}, "can draw values <= 0"),
        ({"mass": {"uniform": [0.8, 0.6]}}, "lo <= hi"),
        ({"mass": -1.0}, "must be > 0"),
        ({"drag": {"uniform": [-0.1, 0.1]}}, "must be >= 0"),
        ({"Ix": {"beta": [1, 2]}}, "expected a number or one of"),
        ({"Ix": {"relative": 1.5}}, "relative must be in [0, 1)"),
    ],
)
def test_plant_errors_name_the_field(obj, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        parse_plant(obj)


def test_gust_is_a_stationary_first_order_gauss_markov_process():
    std, tau, dt = (0.4, 0.2, 0.1), 0.5, 0.01
    phi, q, s0 = gust_coefficients(std, tau, dt)
    assert phi == pytest.approx(math.exp(-dt / tau)) and np.allclose(q, np.array(std) * math.sqrt(1 - phi**2))
    a = gust_sequence(0, 0, 100_000, phi, q, s0)  # 1000 s: 2000 correlation times
    np.testing.assert_allclose(a.std(axis=0), std, rtol=0.05)
    lag = int(tau / dt)  # autocorrelation exp(-1) at one tau
    rho = [np.corrcoef(a[:-lag, i], a[lag:, i])[0, 1] for i in range(3)]
    np.testing.assert_allclose(rho, math.exp(-1), atol=0.05)


@pytest.mark.slow
def test_random_walk_variance_grows_linearly():
    sig, dt, K = np.array([0.02, 0.0, 0.05, 0.01]), 0.01, 401
    b = np.stack([walk_sequence(2, i, K, 4, sig, dt) for i in range(300)])  # (300, K, p)
    np.testing.assert_array_equal(b[:, 0], 0.0)
    var = b[:, -1].var(axis=0)
    t = (K - 1) * dt
    np.testing.assert_allclose(
        var[[0, 2, 3]], sig[[0, 2, 3]] ** 2 * t, rtol=0.25
    )  # 300 draws: ~8 % std error
    assert var[1] == 0.0


def test_scenario_noise_tables():
    sc = Scenario.from_dict(
        {
            "disturbance": {
                "noise_std": {"x": 0.1, "psi": 0.01},
                "walk_std": 0.002,
                "gust": {"std": [0.5, 0.5, 0.1], "tau": 2.0},
            },
            "plant": {"mass": {"relative": 0.1}},
        }
    )
    assert sc.noisy and sc.walking and sc.gusty and sc.plant
    np.testing.assert_array_equal(sensor_levels(sc.noise_std, ["x", "y", "z", "psi"], "f"), [0.1, 0, 0, 0.01])
    again = Scenario.from_dict(sc.to_dict())
    assert again == sc
    plain = Scenario.from_dict({})
    assert "plant" not in plain.to_dict() and "gust" not in plain.to_dict()["disturbance"]
    with pytest.raises(ConfigError, match="no sensor 'q'"):
        sensor_levels((("q", 0.1),), ["x", "y"], "scenario.disturbance.noise_std")
    with pytest.raises(ConfigError, match="tau must be > 0"):
        parse_gust({"std": 0.1, "tau": 0.0})
    with pytest.raises(ConfigError, match="unknown keys"):
        Scenario.from_dict({"disturbance": {"gusts": {}}})
