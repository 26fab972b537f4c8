"""LPV vertex models, scheduling functions (Eq. 47) and the heading-frame coordinates."""

import numpy as np
import pytest

from lpvjax.design.lpv import (
    build_lpv,
    design_dynamics,
    from_design_state,
    scheduling,
    to_design_input,
    to_design_state,
    to_physical_input,
)
from lpvjax.design.model import QuadrotorParams, dynamics
from lpvjax.errors import ConfigError

P = QuadrotorParams()


def test_scheduling_is_the_normalized_gaussian_and_sums_to_one():
    verts = np.array([-1.8, 1.8, 0.0])
    psi = np.linspace(-3, 3, 61)
    rho = np.asarray(scheduling(psi, verts, 0.8))
    mu = np.exp(-0.5 * ((psi[:, None] - verts) / 0.8) ** 2)  # Eq. 47 with paper-notes §3's sign
    np.testing.assert_allclose(rho, mu / mu.sum(1, keepdims=True), rtol=1e-12)
    np.testing.assert_allclose(rho.sum(1), 1.0, rtol=1e-14)
    assert np.all(rho >= 0)
    # far outside the vertex range the weights stay finite (no 0/0)
    assert np.all(np.isfinite(np.asarray(scheduling(40.0, verts, 0.8))))


def test_paper_vertices_match_closed_form_paper_notes_13():
    m = build_lpv(coordinates="paper")
    g = P.g
    for A, B, psi in zip(m.A, m.B, m.psi_vertices):
        c, s = np.cos(psi), np.sin(psi)
        np.testing.assert_allclose(A[6, 4:6], [-g * c, -g * s], atol=1e-12)
        np.testing.assert_allclose(A[7, 4:6], [-g * s, g * c], atol=1e-12)
        Ak = A.copy()
        Ak[6:8, 4:6] = 0
        expected = np.zeros((12, 12))
        expected[[0, 1, 2, 3, 4, 5], [6, 7, 8, 11, 10, 9]] = 1.0
        np.testing.assert_allclose(Ak, expected, atol=1e-12)
        np.testing.assert_allclose(B, m.B[0], atol=1e-14)  # B does not depend on psi
    assert m.B[0][8, 0] == pytest.approx(-1 / P.mass)
    assert m.B[0][9, 1] == pytest.approx(P.arm / P.Ix)


@pytest.mark.slow
def test_heading_vertices_coincide_and_are_constant():
    m = build_lpv()
    for i in range(m.h):
        np.testing.assert_allclose(m.A[i], m.A[0], atol=1e-12)
        np.testing.assert_allclose(m.B[i], m.B[0], atol=1e-12)
    np.testing.assert_allclose(m.A[0][6:8, 4:6], P.g * np.eye(2), atol=1e-12)


def test_coordinate_maps_are_inverse():
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=12)
        np.testing.assert_allclose(np.asarray(from_design_state(to_design_state(x))), x, atol=1e-12)
        u = rng.normal(size=4)
        psi = rng.uniform(-2, 2)
        np.testing.assert_allclose(np.asarray(to_design_input(to_physical_input(u, psi), psi)), u, atol=1e-12)


def test_heading_design_dynamics_is_the_exact_transform_of_eq3():
    # d xi/dt computed by finite differences along the physical trajectory
    rng = np.random.default_rng(4)
    x = rng.normal(scale=0.2, size=12)
    mu = np.asarray(P.hover_input()) + rng.normal(scale=0.3, size=4)
    u = np.asarray(to_physical_input(mu, x[3]))
    h = 1e-6
    xdot = np.asarray(dynamics(x, u, P))
    fd = (np.asarray(to_design_state(x + h * xdot)) - np.asarray(to_design_state(x - h * xdot))) / (2 * h)
    np.testing.assert_allclose(np.asarray(design_dynamics(to_design_state(x), mu, P)), fd, atol=1e-7)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sensors=("x", "y", "zz", "psi")), "unknown state 'zz'"),
        (dict(psi_vertices=()), "psi_vertices is empty"),
        (dict(psi_vertices=(0.0, 0.0)), "duplicates"),
        (dict(sensors=("x", "y", "z")), "must include 'psi'"),
        (dict(sensors=("x", "y", "z", "psi", "theta")), "heading coordinates"),
        (dict(coordinates="polar"), "coordinates"),
    ],
)
def test_bad_config_names_the_field(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        build_lpv(**kwargs)


def test_paper_coordinates_accept_rotated_sensors():
    m = build_lpv(sensors=("x", "y", "z", "psi", "theta", "phi"), coordinates="paper")
    assert m.C.shape == (6, 12) and m.Dd.shape == (6, 1)
    assert m.Dd[4, 0] == 0.0
