"""The detectability bound of IMU faults (lpvjax.design.detectability): an additive fault on the kinematic
filters' input, against an independent batch likelihood computation, its saturation, and the body-to-world map."""

import math

import numpy as np
import pytest
import scipy.linalg

from lpvjax.design import detectability as det
from lpvjax.design import kinematic as kin

SIDX = [0, 1, 2, 3]
DD = [0.2, 0.4, 0.5, 0.3]
R_PHYS = [1.0, 0.0, 0.0, 0.0]


def _model(dt=0.05):
    return kin.discrete_model(SIDX, DD, R_PHYS, kin.parse_figures(None), dt)


def _batch_cov(model, P, N):
    """Covariance ``(N p, N p)`` of the stacked readings, the state starting with covariance ``P``."""
    A, C, Q, R = model["A"], model["C"], model["Q"], model["R"]
    p = C.shape[0]
    covs, powers = [P], [np.eye(len(A))]
    for _ in range(N - 1):
        covs.append(A @ covs[-1] @ A.T + Q)
        powers.append(A @ powers[-1])
    big = np.zeros((N * p, N * p))
    for k in range(N):
        for l in range(k, N):
            c = C @ covs[k] @ powers[l - k].T @ C.T  # Cov(s_k, s_l) = P_k (A^(l-k))^T
            big[k * p : (k + 1) * p, l * p : (l + 1) * p] = c
            big[l * p : (l + 1) * p, k * p : (k + 1) * p] = c.T
        big[k * p : (k + 1) * p, k * p : (k + 1) * p] += R
    return big


def _batch_snr(model, big, f, u, reads=None):
    """sqrt(m^T Cov(y)^-1 m) over the stacked readings (``big``: :func:`_batch_cov`; sensor ``j`` at sample ``k``
    when ``reads[k, j]``); ``m`` the readings' mean shift: ``f_k - C d_k`` with ``d`` the state's shift from the
    input fault, ``d_0 = 0``, ``d_k+1 = A d_k + B u_k``.  No filter involved."""
    A, B, C = model["A"], model["B"], model["C"]
    N, p = f.shape
    d, shift = np.zeros(len(A)), np.zeros((N, p))
    for k in range(N):
        shift[k] = f[k] - C @ d
        d = A @ d + B @ u[k]
    keep = np.ones(N * p, bool) if reads is None else np.asarray(reads, bool).reshape(-1)
    v = shift.reshape(-1)[keep]
    return float(np.sqrt(v @ np.linalg.solve(big[np.ix_(keep, keep)], v)))


def _signals(N, seed):
    rng = np.random.default_rng(seed)
    return [
        (np.zeros((N, 4)), np.outer(np.ones(N), [0.1, 0.0, 0.0, 0.0])),  # an accelerometer step on x
        (np.zeros((N, 4)), np.outer(np.ones(N), [0.0, 0.0, 0.0, 0.01])),  # a yaw-rate step
        (np.zeros((N, 4)), 0.05 * rng.standard_normal((N, 4))),  # any input signal
        (0.05 * rng.standard_normal((N, 4)), 0.05 * rng.standard_normal((N, 4))),  # with a sensor fault
    ]


def test_input_fault_snr_equals_the_batch_likelihood_ratio():
    model = _model()
    P = scipy.linalg.solve_discrete_are(model["A"].T, model["C"].T, model["Q"], model["R"])
    big = _batch_cov(model, P, 40)
    for f, u in _signals(40, 0):
        got = det.fault_snr(model, f, u=u)
        assert got[-1] == pytest.approx(_batch_snr(model, big, f, u), rel=1e-6)
        assert np.all(np.diff(got) >= -1e-12)  # cumulative
    # an input fault moves the readings from the next sample on
    assert det.fault_snr(model, None, u=np.outer(np.ones(3), [0.1, 0, 0, 0]))[0] == 0.0


def test_multirate_input_fault_snr_equals_the_batch_likelihood_ratio_of_the_readings():
    model = _model()
    pf = det.periodic_joint_filter(model, [5, 3, 4, 1])
    for phase in (0, 37):
        reads = pf.reads[(np.arange(30) + phase) % 60]
        big = _batch_cov(model, pf.P[phase], 30)
        for f, u in _signals(30, 1):
            got = det.fault_snr(model, f, periodic=pf, phase=phase, u=u)
            assert got[-1] == pytest.approx(_batch_snr(model, big, f, u, reads), rel=1e-6)


def test_the_periodic_filter_read_every_sample_gives_the_single_rate_snr():
    model = _model()
    pf = det.periodic_joint_filter(model, [1, 1, 1, 1])
    for f, u in _signals(50, 2):
        np.testing.assert_allclose(
            det.fault_snr(model, f, periodic=pf, u=u), det.fault_snr(model, f, u=u), rtol=1e-7
        )
    for yaw in (0.0, 0.7):
        np.testing.assert_allclose(
            det.imu_bias_snr(model, 60, yaw, pf), det.imu_bias_snr(model, 60, yaw), rtol=1e-7
        )


def test_a_step_on_a_channel_with_a_bias_state_saturates_at_the_closed_form():
    """The bias states absorb a constant accelerometer or yaw-rate fault: the SNR stops growing, at
    sqrt(e_inf^T X e_inf); a drift keeps growing."""
    model = _model()
    K, S = det.joint_filter(model)
    for j in (0, 2, 5):
        limit = det.input_step_snr_limit(model, det.imu_direction(j), K, S)
        assert math.isfinite(limit)
        long = det.imu_fault_snr(model, j, np.ones(5000 if j == 5 else 1000), K=K, S=S)  # 250 s, 50 s
        assert long[-1] == pytest.approx(limit, rel=1e-6)
        assert det.imu_bias_snr(model, 10)[j] < 0.9 * limit  # 0.5 s: still short of it
    drift_5s, drift_10s = det.imu_drift_snr(model, 100, dt=0.05), det.imu_drift_snr(model, 200, dt=0.05)
    assert np.all(drift_10s[[0, 1, 2, 5]] > 1.5 * drift_5s[[0, 1, 2, 5]])


def test_an_input_fault_no_state_absorbs_has_no_limit():
    """Without the bias state in its channel (the yaw channel's b_g held at zero), a yaw-rate step leaves a
    steady innovation: the limit is infinite."""
    model = dict(_model())
    model["A"] = model["A"].copy()
    model["A"][-2, -1] = model["A"][-1, -1] = 0.0  # psi+ = psi + dt omega: no gyro bias
    assert det.input_step_snr_limit(model, det.imu_direction("gz")) == math.inf
    assert math.isfinite(det.input_step_snr_limit(model, det.imu_direction("az")))


def test_yaw_turns_the_horizontal_accelerometers_into_the_world_axes():
    """The paper's d on the x velocity makes the world x and y channels differ; at yaw 90 deg the body x axis
    points along world y, and body y along -x."""
    model = _model()
    at0, at90 = det.imu_bias_snr(model, 60, 0.0), det.imu_bias_snr(model, 60, math.pi / 2)
    assert at0[0] < 0.8 * at0[1], at0
    assert at90[0] == pytest.approx(at0[1], rel=1e-9)
    assert at90[1] == pytest.approx(at0[0], rel=1e-9)
    np.testing.assert_allclose(at90[[2, 5]], at0[[2, 5]], rtol=1e-12)  # z and yaw rate do not turn
    at30, at120 = det.imu_bias_snr(model, 60, math.pi / 6), det.imu_bias_snr(model, 60, 2 * math.pi / 3)
    assert at0[0] < at30[0] < at90[0]
    assert at120[1] == pytest.approx(at30[0], rel=1e-9)  # body y at psi + 90 deg is body -x at psi


def test_the_x_and_y_gyros_are_not_in_the_model_and_channels_resolve_by_name():
    model = _model()
    snr = det.imu_bias_snr(model, 20)
    assert np.isnan(snr[[3, 4]]).all() and np.isfinite(snr[[0, 1, 2, 5]]).all()
    assert np.isnan(det.imu_fault_snr(model, "imu.gy", np.ones(5))).all()
    np.testing.assert_array_equal(
        det.imu_fault_snr(model, "imu.az", np.ones(20)), det.imu_fault_snr(model, 2, np.ones(20))
    )
    assert det.imu_fault_snr(model, "az", np.ones(20))[-1] == pytest.approx(snr[2], rel=1e-12)
    with pytest.raises(ValueError, match="unknown IMU channel"):
        det.imu_fault_snr(model, "imu.mx", np.ones(5))


def test_a_multirate_imu_fault_counts_the_readings_of_the_sensors_it_moves_once_they_arrive():
    """At yaw 0 body x moves only the x sensor's channel: a lag of 10 samples on x is 10 fewer samples for it and
    none for body y -- also when the input reaches the measured position only through the velocity."""
    model = _model()
    through_v = dict(model, B=model["B"].copy())
    through_v["B"][[0, 3, 6], [0, 1, 2]] = 0.0  # the position rows of the x, y, z channels
    for m in (model, through_v):
        pf = det.periodic_joint_filter(m, [5, 5, 5, 1])
        late = det.imu_bias_snr(m, 40, periodic=pf._replace(lag=np.array([10, 0, 0, 0])))
        short, now = det.imu_bias_snr(m, 30, periodic=pf), det.imu_bias_snr(m, 40, periodic=pf)
        assert late[0] == pytest.approx(short[0], rel=1e-12)
        assert late[0] < 0.9 * now[0]
        np.testing.assert_allclose(late[[1, 2, 5]], now[[1, 2, 5]], rtol=1e-12)


def test_a_multirate_imu_bias_is_bounded_at_its_worst_onset_phase():
    model = _model()
    pf = det.periodic_joint_filter(model, [5, 3, 4, 1])
    got = det.imu_bias_snr(model, 41, periodic=pf)
    by_phase = np.array(
        [
            [det.imu_fault_snr(model, j, np.ones(41), periodic=pf, phase=h)[-1] for h in range(60)]
            for j in (0, 1, 2, 5)
        ]
    )
    np.testing.assert_allclose(got[[0, 1, 2, 5]], by_phase.min(axis=1), rtol=1e-12)
    assert np.all(by_phase[:3].max(axis=1) > 1.03 * by_phase[:3].min(axis=1))  # the phase matters
    assert np.any(
        by_phase[:, 0] > 1.01 * by_phase.min(axis=1)
    )  # the phase of the onset at a reading is not it
