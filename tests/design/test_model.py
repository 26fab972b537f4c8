"""Nonlinear model (Eq. 3): equilibrium, Jacobian vs finite differences, RK4 order."""

import jax
import numpy as np
import pytest

from lpvjax.design.lpv import linearize
from lpvjax.design.model import QuadrotorParams, dynamics, rk4_step
from lpvjax.errors import ConfigError

P = QuadrotorParams()


def test_hover_is_equilibrium_at_any_yaw_and_position():
    for psi in (-1.8, 0.0, 1.2217, 1.8):
        x = np.zeros(12)
        x[:4] = [0.3, -2.0, 1.0, psi]
        np.testing.assert_allclose(np.asarray(dynamics(x, P.hover_input(), P)), 0.0, atol=1e-12)


def test_closed_form_entries():
    # paper-notes §1–2: inputs enter p, q, r as d/Ix, d/Iy, 1/Iz; w' = g - cos(theta)cos(phi) u1/m
    x = np.zeros(12)
    u = np.array([1.0, 2.0, 3.0, 4.0])
    f = np.asarray(dynamics(x, u, P))
    assert f[8] == pytest.approx(P.g - 1.0 / P.mass)
    assert f[9] == pytest.approx(P.arm / P.Ix * 2.0)
    assert f[10] == pytest.approx(P.arm / P.Iy * 3.0)
    assert f[11] == pytest.approx(4.0 / P.Iz)


def _fd_jac(f, x, h=1e-6):
    x = np.asarray(x, float)
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_finite_differences_at_random_states(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(scale=0.3, size=12)
    u = P.hover_input() + rng.normal(scale=0.5, size=4)
    J = np.asarray(jax.jacfwd(dynamics, argnums=0)(x, u, P))
    Ju = np.asarray(jax.jacfwd(dynamics, argnums=1)(x, u, P))
    np.testing.assert_allclose(J, _fd_jac(lambda z: dynamics(z, u, P), x), atol=1e-7)
    np.testing.assert_allclose(Ju, _fd_jac(lambda v: dynamics(x, v, P), np.asarray(u)), atol=1e-7)


@pytest.mark.slow
@pytest.mark.parametrize("coords", ["paper", "heading"])
def test_vertex_linearization_matches_finite_differences(coords):
    from lpvjax.design.lpv import design_dynamics

    psi = 1.1
    A, B = linearize(psi, P, coords)
    xi0 = np.zeros(12)
    xi0[3] = psi
    mu0 = np.asarray(P.hover_input())
    np.testing.assert_allclose(A, _fd_jac(lambda z: design_dynamics(z, mu0, P, coords), xi0), atol=1e-7)
    np.testing.assert_allclose(B, _fd_jac(lambda v: design_dynamics(xi0, v, P, coords), mu0), atol=1e-7)


def test_rk4_is_fourth_order_on_the_plant():
    x0 = np.zeros(12)
    x0[3:6] = [0.4, 0.2, -0.1]
    x0[9:12] = [0.3, -0.2, 0.5]
    u = np.asarray(P.hover_input()) + np.array([0.5, 0.1, -0.1, 0.05])
    step = jax.jit(lambda x, dt: rk4_step(x, u, dt, P))
    T = 1.0

    def run(n):
        x = x0
        for _ in range(n):
            x = step(x, T / n)
        return np.asarray(x)

    ref = run(1024)
    errs = [np.abs(run(n) - ref).max() for n in (16, 32, 64)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7), orders


def test_params_reject_non_positive():
    with pytest.raises(ConfigError, match="params.mass"):
        QuadrotorParams(mass=0.0)
