"""Observer synthesis (Eq. 17-21, Theorem 1, Corollary 1) against independent computations."""

import warnings

import numpy as np
import pytest
import scipy.signal

from lpvjax.design.lpv import build_lpv
from lpvjax.design.observer import synthesize_observer, t_matrices, weighting
from lpvjax.errors import SynthesisError


def scipy_hinf(A, B, C, D, omega=np.logspace(-4, 3, 3000)):
    """H-infinity norm by scipy's frequency response (independent of lpvjax.design.certificates)."""
    sys = scipy.signal.StateSpace(A, B, C, D)
    _, H = scipy.signal.freqresp(sys, omega) if B.shape[1] == 1 and C.shape[0] == 1 else (None, None)
    if H is None:
        vals = []
        for w in omega:
            G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
            vals.append(np.linalg.norm(G, 2))
        return max(vals)
    return np.abs(H).max()


@pytest.mark.parametrize("sensors", [("x", "y", "z", "psi"), ("x", "y", "z", "psi", "w", "r")])
def test_t_matrices_identities(sensors):
    m = build_lpv(sensors=sensors)
    T1, T2 = t_matrices(m.C, m.Dd)
    np.testing.assert_allclose(T1 + T2 @ m.C, np.eye(12), atol=1e-12)  # Eq. 12
    np.testing.assert_allclose(T2 @ m.Dd, 0.0, atol=1e-12)  # Eq. 13


def test_projector_weighting_annihilates_dd():
    m = build_lpv()
    W = weighting(m.Dd)
    np.testing.assert_allclose(W @ m.Dd, 0.0, atol=1e-14)
    np.testing.assert_allclose(W @ W, W, atol=1e-14)
    np.testing.assert_allclose(W, W.T, atol=1e-14)
    np.testing.assert_allclose(weighting(m.Dd, "identity"), np.eye(4))


@pytest.fixture(scope="module")
def observer():
    m = build_lpv()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return m, synthesize_observer(m.A, m.B, m.R, m.C, m.Dd, weighting(m.Dd), disk=(-0.5, 0.5), decay=0.2)


def test_gains_satisfy_eq_16_to_19(observer):
    m, g = observer
    for i in range(m.h):
        np.testing.assert_allclose(g.N[i], g.T1 @ m.A[i] - g.K[i] @ m.C, atol=1e-10)  # Eq. 18
        np.testing.assert_allclose(g.G[i], g.T1 @ m.B[i], atol=1e-12)  # Eq. 17
        np.testing.assert_allclose(g.T1 @ m.A[i] - g.L[i] @ m.C - g.N[i] @ g.T1, 0, atol=1e-9)  # Eq. 16


def test_poles_in_disk_with_decay_margin(observer):
    m, g = observer
    for N in g.N:
        ev = np.linalg.eigvals(N)
        assert np.all(np.abs(ev + 0.5) < 0.5)
        assert np.all(ev.real < -0.2)


@pytest.mark.slow
def test_gamma_bounds_the_scipy_hinf_norm(observer):
    m, g = observer
    for i in range(m.h):
        assert scipy_hinf(g.N[i], g.Bd[i], g.Cr, g.Dr) <= g.gamma * (1 + 1e-3)


def test_identity_weighting_hits_the_feedthrough_floor():
    # paper-notes §11, §17: with W = I, gamma >= ||D_d|| and the optimum sits at that floor
    m = build_lpv(psi_vertices=(0.0,))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = synthesize_observer(m.A, m.B, m.R, m.C, m.Dd, np.eye(4), decay=0.2)
    floor = np.linalg.norm(m.Dd)
    assert g.gamma >= floor * (1 - 1e-6)
    assert g.gamma == pytest.approx(floor, rel=1e-2)


def test_distinct_vertices_common_lyapunov_and_blend():
    # a genuinely polytopic 3-state example: the two vertices differ
    A = np.array([[[0, 1, 0], [0, 0, 1], [-1, -1, -1.0]], [[0, 1, 0], [0, 0, 1], [-2, -0.5, -1.5]]])
    B = np.zeros((2, 3, 1))
    R = np.array([[[1.0], [0], [0]]] * 2)
    C = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    Dd = np.array([[0.3], [0.1]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = synthesize_observer(A, B, R, C, Dd, weighting(Dd), disk=(-1.0, 0.9), decay=0.2)
    assert not np.allclose(g.N[0], g.N[1])
    for lam in np.linspace(0, 1, 11):
        Nb = lam * g.N[0] + (1 - lam) * g.N[1]
        # the common P certifies every convex combination (quadratic stability)
        assert np.linalg.eigvalsh(Nb.T @ g.P + g.P @ Nb).max() < 0


@pytest.mark.slow
def test_paper_coordinates_are_infeasible_with_a_named_lmi():
    m = build_lpv(coordinates="paper")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SynthesisError, match=r"LMI observer .*(infeasible|not solved).*heading"):
            synthesize_observer(m.A, m.B, m.R, m.C, m.Dd, weighting(m.Dd))
