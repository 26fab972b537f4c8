"""The detection statistics and their calibration (lpvjax.sim.blocks.detector) against closed forms."""

import numpy as np
import pandas as pd
import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim.blocks.detector import DETECTORS, calibrate, check_calibration, statistic

S = ["x", "y", "z", "psi"]


def test_statistic_selects_gos_innovation_or_the_cusum_recursion():
    rng = np.random.default_rng(1)
    r, innov = rng.uniform(0, 1, (50, 4)), rng.normal(0, 0.2, (50, 4))
    mu, scale, drift = np.full(4, 0.4), np.full(4, 5.0), 0.5
    cus = np.zeros(4)
    g_ref = np.zeros(4)
    for k in range(50):
        active = k >= 10
        g_ref = np.maximum(g_ref + (r[k] - mu) * scale - drift, 0.0) if active else np.zeros(4)
        out = {
            d: statistic(np.int32(DETECTORS.index(d)), r[k], innov[k], cus, active, mu, scale, drift)
            for d in DETECTORS
        }
        np.testing.assert_array_equal(np.asarray(out["gos"][0]), r[k])
        np.testing.assert_allclose(np.asarray(out["innovation"][0]), np.abs(innov[k]) * scale, rtol=1e-15)
        np.testing.assert_allclose(np.asarray(out["cusum"][0]), g_ref, rtol=1e-12)
        np.testing.assert_array_equal(np.asarray(out["gos"][1]), cus)  # only the CUSUM carries its state
        cus = np.asarray(out["cusum"][1])
    assert g_ref.max() > 0


def test_calibrate_pools_the_fault_free_pre_windows():
    rng = np.random.default_rng(2)
    n = 40
    m1 = rng.uniform(0.1, 0.2, (n, 4))
    m2 = m1**2 + rng.uniform(0.001, 0.002, (n, 4))
    i2 = rng.uniform(0.01, 0.02, (n, 4))
    tab = pd.DataFrame(
        {
            "status": ["ok"] * (n - 1) + ["diverged"],
            "fault_sensor": -1,
            **{f"cal_rmean_{s}": m1[:, j] for j, s in enumerate(S)},
            **{f"cal_rsq_{s}": m2[:, j] for j, s in enumerate(S)},
            **{f"cal_isq_{s}": i2[:, j] for j, s in enumerate(S)},
        }
    )
    c = calibrate(tab, S)
    ok = slice(0, n - 1)
    np.testing.assert_allclose(c["r_mean"], m1[ok].mean(0))
    np.testing.assert_allclose(c["r_std"], np.sqrt(m2[ok].mean(0) - m1[ok].mean(0) ** 2))
    np.testing.assert_allclose(c["innov_rms"], np.sqrt(i2[ok].mean(0)))
    with pytest.raises(ConfigError, match="fault-free flights"):
        calibrate(tab.assign(status="diverged"), S)


def test_check_calibration_names_what_is_missing():
    mu, sc = check_calibration("gos", None, 4)
    assert (mu == 0).all() and (sc == 1).all()
    with pytest.raises(ConfigError, match="lpvjax tune --detector cusum --calibration GOS_THR.json"):
        check_calibration("cusum", None, 4)
    with pytest.raises(ConfigError, match="positive spreads"):
        check_calibration("innovation", {"innov_rms": [0.1, 0.0, 0.1, 0.1]}, 4)
    mu, sc = check_calibration("cusum", {"r_mean": [1, 2, 3, 4], "r_std": [1, 2, 4, 5]}, 4)
    np.testing.assert_allclose(sc, [1, 0.5, 0.25, 0.2])
