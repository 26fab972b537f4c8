"""Tracking controller (Eq. 36-46): structure, certificates, nonlinear closed loop."""

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.design.controller import augmented, relaxed, synthesize_controller
from lpvjax.design.lpv import scheduling, to_design_state, to_physical_input
from lpvjax.design.model import QuadrotorParams, rk4_step


def test_augmented_system_blocks_eq36():
    rng = np.random.default_rng(0)
    A, B, R = rng.normal(size=(2, 3, 3)), rng.normal(size=(2, 3, 2)), rng.normal(size=(2, 3, 1))
    Ct, Dt = np.array([[1.0, 0, 0]]), np.array([[0.4]])
    Ab, Bb, BRw = augmented(A, B, R, Ct, Dt)
    np.testing.assert_array_equal(Ab[1, :3, :3], A[1])
    np.testing.assert_array_equal(Ab[1, 3:, :3], -Ct)
    np.testing.assert_array_equal(Ab[1, :, 3:], 0)
    np.testing.assert_array_equal(Bb[0, 3:], 0)
    np.testing.assert_array_equal(BRw[0, 3:, 0], -Dt[:, 0])
    np.testing.assert_array_equal(BRw[0, 3:, 1:], np.eye(1))


def test_relaxation_covers_ordered_pairs_paper_notes_18():
    calls = []

    def ups(i, j):
        calls.append((i, j))
        return -np.eye(1)

    cons = relaxed(lambda i, j: __import__("cvxpy").Constant(ups(i, j)), 3)
    assert len(cons) == 3 + 6  # Upsilon_ii for every i, and every ordered pair i != j
    assert {(0, 1), (1, 0), (2, 0), (0, 2)} <= set(calls)


def test_default_controller_certified_and_gamma_c_at_least_dc_gain(default_design):
    a = default_design.arrays
    Acl, alpha = a["controller_Acl"], float(a["controller_alpha"])
    h = Acl.shape[0]
    for i in range(h):
        ev = np.linalg.eigvals(Acl[i, i])
        assert ev.real.max() < -alpha
        assert np.abs(ev).max() < default_design.meta["config"]["ctrl_radius"]
    # paper-notes §10: the channel w -> x_c has DC gain >= 1, so gamma_c >= 1 (the paper's 0.4501 cannot hold)
    n, t = 12, 4
    Ab, Bb, BRw = augmented(a["A"], a["B"], a["R"], a["Ct"], a["Dt"])
    G0 = -np.linalg.solve(Acl[0, 0], BRw[0])
    assert np.linalg.norm(G0, 2) >= 1.0
    gamma_c = float(a["controller_gamma"])
    assert gamma_c >= np.linalg.norm(G0, 2) * (1 - 1e-6)
    # frequency sweep of the closed loop: gamma_c bounds it
    omega = np.logspace(-3, 2, 400)
    peak = max(np.linalg.norm(np.linalg.solve(1j * w * np.eye(n + t) - Acl[0, 0], BRw[0]), 2) for w in omega)
    assert peak <= gamma_c * (1 + 1e-3)
    assert default_design.meta["controller_max_gain"] < 1e4


def test_polytopic_controller_blended_closed_loop_is_stable():
    # genuinely different vertices (double integrator whose input gain rotates)
    h = 3
    A = np.zeros((h, 2, 2))
    A[:, 0, 1] = 1.0
    B = np.stack([np.array([[0.0], [b]]) for b in (1.0, 1.6, 0.7)])
    R = np.zeros((h, 2, 1))
    R[:, 1, 0] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = synthesize_controller(A, B, R, np.array([[1.0, 0]]), np.array([[0.0]]), alpha=0.5, radius=8.0)
    assert not np.allclose(c.K[0], c.K[1])
    verts = np.array([-1.0, 0.0, 1.0])
    for psi in np.linspace(-1.5, 1.5, 31):
        rho = np.asarray(scheduling(psi, verts, 0.8))
        Ab = np.einsum("i,j,ijkl->kl", rho, rho, c.Acl)
        assert np.linalg.eigvals(Ab).real.max() < 0


@functools.lru_cache(maxsize=1)
def _closed_loop_fn(K, verts, sigma, u_eq, Ct, coords):
    """15 s of Eq. 3 + u = K(rho)[x; eps] with true state feedback, one jitted scan (compiled once, psi0 traced)."""
    K, verts, u_eq, Ct = (jnp.asarray(np.frombuffer(a, float).reshape(sh)) for a, sh in (K, verts, u_eq, Ct))
    P = QuadrotorParams()
    dt = 0.01

    def body(carry, _):
        x, eps, w = carry
        xi = to_design_state(x, coords)
        rho = scheduling(x[3], verts, sigma)
        mu = u_eq + jnp.einsum("j,jab,b->a", rho, K, jnp.concatenate([xi, eps]))
        u = to_physical_input(mu, x[3], coords, P)
        return (rk4_step(x, u, dt, P), eps + dt * (w - Ct @ xi), w), None

    def run(psi0):
        w = jnp.array([0.5, -0.3, -1.0, psi0 + 0.3])  # step away from the start
        x0 = jnp.zeros(12).at[3].set(psi0)
        (x, _, _), _ = jax.lax.scan(body, (x0, jnp.zeros(4), w), None, length=1500)
        return x, w

    return jax.jit(run)


@pytest.mark.parametrize("psi0", [-1.8, -0.9, 0.0, 1.2217, 1.8])
def test_nonlinear_closed_loop_converges_over_scheduling_range(default_design, psi0):
    """Nonlinear plant (Eq. 3) + u = K(rho)[x; eps] with true state feedback, 15 s."""
    a = default_design.arrays
    key = lambda v: (np.ascontiguousarray(v, float).tobytes(), np.shape(v))  # noqa: E731
    fn = _closed_loop_fn(
        key(a["controller_K"]),
        key(a["psi_vertices"]),
        float(a["sigma"]),
        key(a["u_eq"]),
        key(a["Ct"]),
        default_design.coordinates,
    )
    x, w = (np.asarray(v) for v in fn(psi0))
    assert np.all(np.isfinite(x))
    np.testing.assert_allclose(
        a["Ct"] @ np.asarray(to_design_state(x, default_design.coordinates)), w, atol=0.05
    )
