"""The simulated plant (lpvjax.sim.plant) against Eq. 3 and closed forms."""

import jax
import numpy as np

from lpvjax.design.model import QuadrotorParams, dynamics, rk4_step
from lpvjax.sim.plant import plant_dynamics, plant_step
from lpvjax.sim.uncertainty import nominal_plant

P = QuadrotorParams()
X = np.array([0.1, -0.2, -1.0, 0.7, 0.05, -0.03, 0.3, -0.1, 0.2, 0.02, -0.01, 0.04])
U = np.array([7.2, 0.1, -0.05, 0.02])


def test_nominal_plant_is_eq3():
    pv = nominal_plant(P)
    np.testing.assert_array_equal(np.asarray(plant_dynamics(X, U, pv, P.g)), np.asarray(dynamics(X, U, P)))
    np.testing.assert_allclose(
        np.asarray(plant_step(X, U, 0.01, pv, P.g)), np.asarray(rk4_step(X, U, 0.01, P)), rtol=0, atol=1e-15
    )


def test_coefficients_mass_and_drag():
    pv = nominal_plant(P).copy()
    pv[0], pv[5], pv[6], pv[7] = 0.8, 1.1, 0.9, 0.3  # mass, k_thrust, k_torque, drag
    got = np.asarray(plant_dynamics(X, U, pv, P.g))
    heavier = QuadrotorParams(mass=0.8)
    want = np.array(dynamics(X, U * np.array([1.1, 1.1, 1.1, 0.9]), heavier))
    want[6:9] -= 0.3 / 0.8 * X[6:9]  # linear drag -c/m v
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


def test_plant_parameters_are_traced():
    f = jax.jit(lambda pv: plant_step(X, U, 0.01, pv, P.g))
    a = f(nominal_plant(P))
    b = f(nominal_plant(P) * np.array([1.1] + [1.0] * 7))
    assert f._cache_size() == 1 and not np.allclose(a, b)
