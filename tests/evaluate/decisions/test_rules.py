"""Isolation rules against hand-built alarm sequences, and the fault directions against the prepared design."""

import numpy as np
import pytest
from design_stub import cached_stub

from lpvjax.errors import ConfigError
from lpvjax.evaluate.decisions.rules import (
    NONE,
    UNKNOWN,
    apply_rule,
    directional_rule,
    earliest_rule,
    fault_directions,
    window_rule,
)
from lpvjax.sim.prepare import prepare_design

INF = np.inf
GOS = 1 - np.eye(4, dtype=int)


def test_earliest_decides_when_p_minus_1_residuals_have_alarmed():
    fp = np.array(
        [
            [0.0, 0.1, INF, 0.3],  # r2 silent when the third alarm arrives: z
            [0.0, 0.1, 2.5, 0.3],  # r2 alarms later (the controller's reaction): still z for "earliest"
            [0.0, 0.0, 0.0, 0.0],  # all at once: no unique column
            [INF, INF, INF, INF],  # nothing: none
            [0.0, 0.1, INF, 3.0],  # the third alarm comes after the window: unknown
            [0.2, 0.2, 0.2, INF],  # ties enter together: psi
        ]
    )
    iso, sig = earliest_rule(fp, GOS, window=2.0)
    assert iso.tolist() == [2, 2, UNKNOWN, NONE, UNKNOWN, 3]
    np.testing.assert_array_equal(sig[1], [1, 1, 0, 1])
    iso_w, _ = window_rule(fp, GOS, window=2.0)
    assert iso_w.tolist() == [2, 2, UNKNOWN, NONE, UNKNOWN, 3]
    iso_w, _ = window_rule(fp, GOS, window=3.0)  # the late r2 alarm spoils the peak signature
    assert iso_w[1] == UNKNOWN and earliest_rule(fp, GOS, window=3.0)[0][1] == 2
    with pytest.raises(ConfigError, match="window"):
        earliest_rule(fp, GOS, window=-1.0)
    with pytest.raises(ConfigError, match="unknown isolation rule"):
        apply_rule("best", fp, GOS, 2.0)


def test_fault_directions_are_the_residual_jumps_of_the_prepared_step():
    """V[k, j] against an independent path: the y -> residual block of the simulator's fused matrix M1."""
    d = cached_stub()
    V = fault_directions(d)
    D, info = prepare_design(d)
    h, m, p = info.h, info.m, info.p
    iy = info.n_obs + info.t
    M1 = np.asarray(D.M1)
    for k in range(p):
        block = M1[iy : iy + p, h * m + k * (p - 1) : h * m + (k + 1) * (p - 1)]  # y -> r^k (row convention)
        np.testing.assert_allclose(V[k], np.linalg.norm(block, axis=1), rtol=1e-12, atol=1e-15)
    assert np.all(np.diag(V) == 0) and np.all(V[~np.eye(p, dtype=bool)] > 0)


def test_directional_rule_picks_the_best_direction_with_noise():
    rng = np.random.default_rng(0)
    V = 1 - np.eye(4) + 0.3 * rng.random((4, 4)) * (1 - np.eye(4))
    mu, sd = np.full(4, 0.2), np.full(4, 0.05)
    truth = rng.integers(0, 4, 400)
    amp = rng.uniform(0.3, 1.0, 400)
    early = mu + amp[:, None] * V[:, truth].T + sd * rng.normal(size=(400, 4))
    iso, sig = directional_rule(early, np.ones(400, bool), V, mu, sd)
    assert np.mean(iso == truth) > 0.97
    np.testing.assert_array_equal(sig, V[:, iso].T > 0)
    iso, _ = directional_rule(early, np.zeros(400, bool), V, mu, sd)  # not detected: no decision
    assert (iso == NONE).all()
    with pytest.raises(ConfigError, match="std > 0"):
        directional_rule(early, np.ones(400, bool), V, mu, np.zeros(4))
    with pytest.raises(ConfigError, match="needs the onset response"):
        apply_rule("directional", np.zeros((3, 4)), GOS, 2.0)
