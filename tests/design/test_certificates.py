"""Independent certificates: pass on the default design, fail on deliberately broken ones."""

import numpy as np
import pytest
import scipy.signal

from lpvjax.design.certificates import hamiltonian_below, hinf_sweep, verify_arrays
from lpvjax.errors import CertificateError


def test_default_design_passes_every_certificate(default_design):
    rep = verify_arrays(default_design.arrays)
    assert rep.ok, rep.table()
    names = {c.name for c in rep.checks}
    assert {
        "observer_disk",
        "observer_hinf",
        "controller_alpha",
        "controller_blended",
        "lyapunov_pd",
    } <= names
    assert {f"bank{k}_hinf" for k in range(4)} <= names


def test_hinf_sweep_matches_scipy_and_hamiltonian():
    rng = np.random.default_rng(1)
    for _ in range(3):
        A = rng.normal(size=(5, 5))
        A -= (np.linalg.eigvals(A).real.max() + 0.3) * np.eye(5)
        B, C, D = rng.normal(size=(5, 2)), rng.normal(size=(3, 5)), 0.1 * rng.normal(size=(3, 2))
        norm = hinf_sweep(A, B, C, D)
        omega = np.logspace(-3, 3, 20000)
        _, H = scipy.signal.freqresp(scipy.signal.StateSpace(A, B[:, :1], C[:1], D[:1, :1]), omega)
        assert hinf_sweep(A, B[:, :1], C[:1], D[:1, :1]) == pytest.approx(np.abs(H).max(), rel=1e-4)
        assert hamiltonian_below(A, B, C, D, norm * 1.01)
        assert not hamiltonian_below(A, B, C, D, norm * 0.99)


def _broken(design, **edits):
    arrays = {k: np.array(v, copy=True) for k, v in design.arrays.items()}
    for k, f in edits.items():
        arrays[k] = f(arrays[k])
    return verify_arrays(arrays)


@pytest.mark.parametrize(
    "key, edit, check",
    [
        ("observer_N", lambda N: N + 0.7 * np.eye(N.shape[1]), "observer_disk"),
        ("bank2_N", lambda N: N - 0.9 * np.eye(N.shape[1]), "bank2_disk"),
        ("observer_gamma", lambda g: g * 1e-4, "observer_hinf"),
        ("observer_W", lambda W: W * 1e4, "observer_hinf"),  # the weighting that runs scales r
        # a stored by-product that no longer matches the gains that run
        ("bank1_Bd", lambda B: B * 1e4, "bank1_error_system"),
        ("controller_Acl", lambda A: A + 3.0 * np.eye(A.shape[-1]), "controller_consistent"),
        # the gains that run: certified from themselves, not from the stored closed loop or error system
        ("controller_K", lambda K: K * 0.0, "controller_alpha"),
        ("controller_K", lambda K: K * -1.0, "controller_blended"),
        ("bank1_L", lambda L: L + 1e-2, "bank1_unbiased"),
        ("observer_G", lambda G: G * 1.1, "observer_unbiased"),
        ("controller_alpha", lambda a: a * 0 + 5.0, "controller_alpha"),
        ("observer_P", lambda P: -P, "lyapunov_pd"),
        ("observer_N", lambda N: N + 0.45 * np.eye(N.shape[1]), "closed_loop"),
    ],
)
def test_each_check_fails_on_a_broken_design(default_design, key, edit, check):
    rep = _broken(default_design, **{key: edit})
    assert check in rep.failed, rep.table()
    with pytest.raises(CertificateError, match=check):
        rep.raise_if_failed()
