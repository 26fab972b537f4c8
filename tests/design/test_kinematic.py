"""Design of the IMU-driven kinematic filters (lpvjax.design.kinematic): independent checks of the DARE gains,
the whitening and the directions, and the one-line errors."""

import numpy as np
import pytest

from lpvjax.design import kinematic as kin
from lpvjax.errors import ConfigError

SIDX, DD, RPHYS = [0, 1, 2, 3], [0.2, 0.4, 0.5, 0.3], [1.0] + [0.0] * 11


@pytest.fixture(scope="module")
def filt():
    return kin.design_filter(SIDX, DD, RPHYS, None, 0.01)


def test_gain_table_reaches_the_dare_gain(filt):
    """The time-varying Riccati recursion (a loop) ends at the DARE's steady gain (scipy), from a wide prior."""
    assert filt["K"].shape[1:] == (11, 4) and len(filt["K"]) <= kin.MAX_TABLE
    # the bias states converge slowly: after the table's 60 s the gain is within 1e-3 of the steady one
    np.testing.assert_allclose(filt["K"][-1], filt["K_ss"], atol=1e-3 * np.abs(filt["K_ss"]).max())
    assert (
        np.abs(filt["K"][0]).max() > 5 * np.abs(filt["K_ss"]).max()
    )  # the start is fast, not the steady gain
    A, C = filt["A"], filt["C"]
    assert np.abs(np.linalg.eigvals(A @ (np.eye(11) - filt["K_ss"] @ C))).max() < 1.0


def test_decoupled_channels_and_model_closed_form(filt):
    """Block diagonal: sensor j's gain acts only on its own channel; the axis model is the constant-acceleration
    kinematics with the bias subtracted, the yaw model the gyro integration."""
    K = filt["K_ss"]
    for j, (off, _kind, size) in enumerate(kin.channels(SIDX)):
        mask = np.zeros(11, bool)
        mask[off : off + size] = True
        assert np.all(K[~mask, j] == 0) and np.all(K[mask, j] != 0)
    dt = 0.01
    np.testing.assert_allclose(filt["A"][0:3, 0:3], [[1, dt, -dt * dt / 2], [0, 1, -dt], [0, 0, 1]])
    np.testing.assert_allclose(filt["B"][0:3, 0], [dt * dt / 2, dt, 0])
    np.testing.assert_allclose(filt["A"][9:11, 9:11], [[1, -dt], [0, 1]])
    assert filt["B"][9, 3] == dt


def test_whitened_innovations_have_unit_covariance(filt):
    """Monte Carlo of the filter on its own model (NumPy, fixed seed, correlated d on every sensor): the
    members' whitened innovations have covariance I within 10 % after the start."""
    rng = np.random.default_rng(0)
    A, B, C, Q, R = (filt[k] for k in ("A", "B", "C", "Q", "R"))
    w, V = np.linalg.eigh(Q)
    Lq = V @ np.diag(np.sqrt(np.clip(w, 0, None)))  # Q is singular (rank-one accelerometer blocks)
    Lr = np.linalg.cholesky(R)
    e = np.zeros(11)  # estimation error at the steady state
    K = filt["K_ss"]
    out = []
    for _ in range(20000):
        nu = -C @ e + Lr @ rng.standard_normal(4)
        out.append(nu)
        e = A @ (e + K @ nu) + Lq @ rng.standard_normal(11)  # e = x_hat - x: its update and prediction
    nu = np.array(out)[1000:]
    for k in range(4):
        keep = [j for j in range(4) if j != k]
        w = nu[:, keep] @ filt["W"][k].T
        np.testing.assert_allclose(np.cov(w.T), np.eye(3), atol=0.1)


def test_directions_are_column_norms_with_zero_diagonal(filt):
    V = kin.directions(filt["W"])
    assert np.all(np.diag(V) == 0) and np.all(V[~np.eye(4, dtype=bool)] > 0)
    np.testing.assert_allclose(V[1, 0], np.linalg.norm(filt["W"][1][:, 0]))
    np.testing.assert_allclose(V[0, 3], np.linalg.norm(filt["W"][0][:, 2]))


def test_bad_figures_and_sensors_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"kinematic: unknown figure 'accel'"):
        kin.parse_figures({"accel": 1.0})
    with pytest.raises(ConfigError, match=r"kinematic.tilt_std must be a finite number > 0"):
        kin.parse_figures({"tilt_std": -1.0})
    with pytest.raises(ConfigError, match=r"sensor 1 measures state 6.*residuals = 'paper'"):
        kin.channels([0, 6])


@pytest.mark.parametrize("figure", kin.FIGURE_NAMES)
def test_a_figure_outside_double_precision_is_refused_before_any_solve(figure):
    # 1e300 overflowed (OverflowError) in the filters' covariances; the design config refuses it up front
    from lpvjax.design.file import DesignConfig

    for v in (1e300, 1e-300):
        with pytest.raises(ConfigError, match=rf"kinematic.{figure} must be in 1e-12 \.\. 10000"):
            DesignConfig(residuals="imu", kinematic={figure: v})
    lo, hi = kin.FIGURE_RANGE
    assert kin.parse_figures({figure: lo})[figure] == lo and kin.parse_figures({figure: hi})[figure] == hi


def test_figures_without_a_riccati_solution_are_a_synthesis_error():
    # in range one by one, but together the filters' DARE has no solution: one line, not a LinAlgError
    from design_stub import cached_stub

    from lpvjax.design.synthesis import kinematic_filter
    from lpvjax.errors import SynthesisError

    m = cached_stub().model
    with pytest.raises(SynthesisError, match=r"kinematic filters' Riccati equation has no finite solution"):
        kinematic_filter(m.sensor_idx, m.Dd[:, 0], m.R[0][:, 0], {"gyro_noise": 1e4, "gyro_bias_walk": 1e-12})


def test_design_config_checks_the_residual_generator():
    from lpvjax.design.file import DesignConfig

    with pytest.raises(ConfigError, match=r"residuals must be one of 'paper', 'imu', got 'ekf'"):
        DesignConfig(residuals="ekf")
    with pytest.raises(ConfigError, match=r"kinematic: unknown figure 'x'"):
        DesignConfig(residuals="imu", kinematic={"x": 1.0})
    assert DesignConfig().as_dict()["residuals"] == "paper" and DesignConfig().as_dict()["kinematic"] is None
    assert DesignConfig(residuals="imu").as_dict()["residuals"] == "imu"
    with pytest.raises(ConfigError, match=r"kinematic: .*need residuals = 'imu' \(residuals is 'paper'"):
        DesignConfig(kinematic={"tilt_std": 0.01})
