"""The plant block (lpvjax.sim.blocks.plant): the realization's Eq. 3, rotor drag and the plant events against
Eq. 3, closed forms and the NumPy references (x64 by conftest)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.design.model import QuadrotorParams, dynamics, rk4_step
from lpvjax.errors import ConfigError
from lpvjax.sim.blocks.plant import (
    DragCoefficients,
    PlantParams,
    drag_acceleration,
    drag_acceleration_np,
    drag_term,
    event_params,
    mass_factor,
    mass_factor_np,
    parse_mass_step,
    parse_thrust_decay,
    plant_dynamics,
    plant_step,
    rotation,
    rotation_np,
    thrust_factor,
    thrust_factor_np,
)
from lpvjax.sim.uncertainty import PLANT_FIELDS, nominal_plant

NOM = P = QuadrotorParams()
X = np.array([0.1, -0.2, -1.0, 0.7, 0.05, -0.03, 0.3, -0.1, 0.2, 0.02, -0.01, 0.04])
U = np.array([7.2, 0.1, -0.05, 0.02])


def _nominal() -> PlantParams:
    return PlantParams.from_table(nominal_plant(P))


def test_nominal_plant_is_eq3():
    pv = _nominal()
    np.testing.assert_array_equal(np.asarray(plant_dynamics(X, U, pv, P.g)), np.asarray(dynamics(X, U, P)))
    np.testing.assert_allclose(
        np.asarray(plant_step(X, U, 0.01, pv, P.g)), np.asarray(rk4_step(X, U, 0.01, P)), rtol=0, atol=1e-15
    )


def test_coefficients_mass_and_drag():
    pv = _nominal()._replace(mass=0.8, k_thrust=1.1, k_torque=0.9, drag=0.3)
    got = np.asarray(plant_dynamics(X, U, pv, P.g))
    heavier = QuadrotorParams(mass=0.8)
    want = np.array(dynamics(X, U * np.array([1.1, 1.1, 1.1, 0.9]), heavier))
    want[6:9] -= 0.3 / 0.8 * X[6:9]  # linear drag -c/m v
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


def test_plant_parameters_are_traced():
    f = jax.jit(lambda pv: plant_step(X, U, 0.01, pv, P.g))
    a = f(_nominal())
    b = f(_nominal()._replace(mass=_nominal().mass * 1.1))
    assert f._cache_size() == 1 and not np.allclose(a, b)  # pyright: ignore[reportAttributeAccessIssue]


def test_plant_parameters_are_the_draws_named_columns():
    table = nominal_plant(P)[None, :] * np.array([[1.0], [1.1], [0.9]])  # (3, 8): three realizations
    batched = PlantParams.from_table(table)
    assert PlantParams._fields == PLANT_FIELDS
    for j, name in enumerate(PLANT_FIELDS):
        np.testing.assert_array_equal(getattr(batched, name), table[:, j])
    np.testing.assert_array_equal(np.asarray(PlantParams.from_table(table[1])), table[1])  # one row: scalars


def test_batched_plant_parameters_vmap_to_the_per_realization_steps():
    # three realizations' named fields, (3,) each, through the vmapped step, in a wind: each gets its scalars
    table = nominal_plant(P)[None, :] * np.array([[1.0], [1.1], [0.9]])
    batched = PlantParams.from_table(table)._replace(drag=np.array([0.0, 0.1, 0.2]))
    wind, rotor = np.array([2.0, -1.0, 0.3]), DragCoefficients(xy=0.3, z=0.1, quad=0.01)
    f = jax.jit(lambda pv: plant_step(X, U, 0.01, pv, P.g, wind=wind, rotor=rotor))
    got = np.asarray(jax.jit(jax.vmap(f))(batched))
    rows = [PlantParams._make(a[i] for a in batched) for i in range(3)]  # realization i: its scalars
    want = np.stack([np.asarray(f(row)) for row in rows])
    np.testing.assert_array_equal(got, want)
    assert not np.array_equal(got[0], got[1])


# ---- rotor drag


def test_drag_against_a_hand_computation():
    # pitch 30 deg, airspeed 1 m/s along world x (v = 3, w = 2): body airspeed [c, 0, s], body drag
    # -[c_xy c, 0, c_z s], world x: -(c_xy c^2 + c_z s^2) = -(0.3 * 0.75 + 0.1 * 0.25) = -0.25,
    # world z: -(c_z - c_xy) s c = 0.2 * 0.5 * 0.8660 = 0.08660; bluff: -0.01 * |1| * [1, 0, 0]
    coef = DragCoefficients(xy=0.3, z=0.1, quad=0.01)
    att = np.array([0.0, math.radians(30.0), 0.0])
    v, w = np.array([3.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0])
    expect = [-0.26, 0.0, 0.2 * 0.5 * math.sqrt(3) / 2]
    got = drag_acceleration(jnp.asarray(v), jnp.asarray(w), jnp.asarray(att), coef)
    np.testing.assert_allclose(np.asarray(got), expect, rtol=0, atol=1e-15)
    np.testing.assert_allclose(drag_acceleration_np(v, w, att, coef), expect, rtol=0, atol=1e-15)


def test_drag_jax_matches_numpy_and_the_model_rotation():
    rng = np.random.default_rng(0)
    coef = DragCoefficients(xy=0.37, z=0.12, quad=0.02)
    f = jax.jit(drag_acceleration)
    for _ in range(5):
        v, w, att = rng.normal(size=3), rng.normal(size=3) * 2, rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(
            np.asarray(f(v, w, att, coef)), drag_acceleration_np(v, w, att, coef), rtol=0, atol=1e-14
        )
        np.testing.assert_allclose(np.asarray(rotation(att)), rotation_np(att), rtol=0, atol=1e-15)
        # the thrust direction of Eq. 3 is -R e3: du/dt = -R[:, 2] u1 / m + g e3
        x = np.concatenate([np.zeros(3), att, rng.normal(size=6)])
        dx = np.asarray(dynamics(x, np.array([5.0, 0, 0, 0]), NOM))
        np.testing.assert_allclose(
            dx[6:9], -rotation_np(att)[:, 2] * 5.0 / NOM.mass + [0, 0, NOM.g], atol=1e-14
        )


def test_drag_without_wind_is_the_plants_linear_drag():
    # c_xy = c_z = drag / m and no wind: -R c I R^T v = -(drag / m) v, the plant's term on x[6:9]
    drag = 0.105
    plant = PlantParams.from_table(nominal_plant(NOM))._replace(drag=drag)
    x = np.concatenate([[0.1, 0.2, -1.0], [0.3, 0.2, -0.1], [1.0, -2.0, 0.5], [0.1, 0.0, 0.2]])
    u = NOM.hover_input()
    with_drag = np.asarray(plant_dynamics(x, u, plant, NOM.g))
    without = np.asarray(plant_dynamics(x, u, plant._replace(drag=0.0), NOM.g))
    c = drag / NOM.mass
    term = np.asarray(drag_term(jnp.asarray(x), jnp.zeros(3), DragCoefficients(xy=c, z=c, quad=0.0)))
    np.testing.assert_allclose(with_drag - without, term, rtol=0, atol=1e-15)


# ---- thrust decay and mass step


def test_thrust_decay_and_mass_step():
    ev = event_params(dt=0.01, thrust_rate=0.002, mass_step=(30.0, 0.2))
    assert int(ev.k_mass) == 3000  # ceil(30 / 0.01 - 1e-6)
    for t in (0.0, 10.0, 60.0, 600.0):
        assert float(thrust_factor(t, ev)) == pytest.approx(max(1 - 0.002 * t, 0), abs=1e-15)
        assert float(thrust_factor(t, ev)) == thrust_factor_np(t, ev)
    assert float(thrust_factor(600.0, ev)) == 0.0  # floored
    for k, want in ((0, 1.0), (2999, 1.0), (3000, 1.2), (6000, 1.2)):
        assert float(mass_factor(jnp.int32(k), ev)) == pytest.approx(want, abs=1e-15) == mass_factor_np(k, ev)
    never = event_params(dt=0.01)
    assert float(mass_factor(jnp.int32(10**6), never)) == 1.0 and float(thrust_factor(50.0, never)) == 1.0


@pytest.mark.parametrize(
    "obj, msg",
    [
        ("soon", "scenario.disturbance.mass_step must be a table"),
        ({"time": 30.0}, "scenario.disturbance.mass_step needs time"),
        ({"time": 30.0, "delta": 0.1, "inertia": 1}, "unknown keys ['inertia']"),
        ({"time": -1.0, "delta": 0.1}, "scenario.disturbance.mass_step.time must be >= 0"),
        ({"time": 1.0, "delta": -1.0}, "scenario.disturbance.mass_step.delta must be > -1"),
    ],
)
def test_mass_step_errors_name_the_field(obj, msg):
    with pytest.raises(ConfigError, match=None) as exc:
        parse_mass_step(obj)
    assert msg in str(exc.value)


def test_thrust_decay_errors_name_the_field():
    assert parse_thrust_decay(0.001) == 0.001
    for bad, msg in ((-0.1, "must be >= 0"), ("fast", "must be a finite number")):
        with pytest.raises(ConfigError) as exc:
            parse_thrust_decay(bad)
        assert f"scenario.disturbance.thrust_decay {msg}" in str(exc.value)
