"""NumPy reference of the IMU and the kinematic residual generator (:mod:`lpvjax.sim.blocks.imu`,
:mod:`lpvjax.sim.blocks.kinematic`), and of the plant events (:mod:`lpvjax.sim.blocks.plant`), for
:func:`lpvjax.sim.reference.reference_run`.

Written again from the equations with loops over the members (not the flattened matrices of
:func:`lpvjax.sim.blocks.kinematic.kinematic_design`); the filters' gains come from the design layer
(:func:`lpvjax.design.kinematic.design_filter`), the random numbers from the same streams.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from ...choices import AttitudeModel, Residuals
from ...design import kinematic as kin
from ...design.file import as_design
from ...errors import DesignFileError
from .attitude import SPIN_BIAS, SPIN_MAG
from .imu import estimator, imu_normals, imu_params, parse_imu_table, specific_force_np, tilt_normals
from .plant import PlantParams, event_params, mass_factor_np, rotation_np, thrust_factor_np

__all__ = ["setup", "plant_at", "init", "residuals", "imu", "update", "mahony_level", "mahony_update"]


def setup(c: SimpleNamespace, design, scenario, seed: int, index: int) -> None:
    """Add the events and, for a design with ``residuals = "imu"``, the filters and IMU sequences to ``c``."""
    c.events = (
        event_params(scenario.dt, scenario.thrust_decay, scenario.mass_step)
        if (scenario.thrust_decay or scenario.mass_step is not None)
        else None
    )
    c.kin = None
    d = as_design(design)
    kf = d.kinematic
    if d.meta.get("residuals", Residuals.PAPER) != Residuals.IMU:
        return
    if kf is None:
        raise DesignFileError("the design has no kinematic filter (residuals 'imu'); re-run 'lpvjax design'")
    F = kin.design_filter(c.sidx, c.Dd, kf.r_phys, kf.figure_dict(), c.dt, kf.suite)
    table = dict(scenario.imu if scenario.imu is not None else parse_imu_table({}))
    ip = imu_params(table, c.dt)
    mahony = estimator(table) == AttitudeModel.MAHONY
    phi = 0.0 if mahony else math.exp(-c.dt / table["tilt_tau"])
    n0, nk = imu_normals(seed, index, c.K)
    e0, ek = tilt_normals(seed, index, c.K)
    c.kin = SimpleNamespace(
        A=F["A"],
        B=F["B"],
        C=F["C"],
        K=F["K"],
        W=np.asarray(kf.W, float),
        white=np.asarray(ip.white),
        walk=np.asarray(ip.walk),
        bias0=np.asarray(ip.bias0) * n0,
        nk=nk,
        ek=ek,
        phi=phi,
        q=0.0 if mahony else table["tilt_std"] * math.sqrt(1 - phi * phi),
        tilt0=np.zeros(3) if mahony else table["tilt_std"] * e0,
        bias_at=None,
        suite=kf.suite,
        att=SimpleNamespace(
            **{k: table[k] for k in ("w_acc", "w_mag", "w_bias", "bias_max", "acc_comp")},
            aligned=table.get("aligned", False),
        )
        if mahony
        else None,
    )
    if kf.suite is not None:  # the multi-rate filters on the delayed horizon
        S = np.diag(np.asarray(F["S"], float))
        c.kin.Sinv, c.kin.lag = S**-0.5, np.asarray(F["lag"], int)
        c.kin.delay = int(c.kin.lag.max())
        c.kin.Cp = np.zeros((c.p, F["A"].shape[0]))  # the positions and yaw without the wander
        for j, (off, _kind, _size) in enumerate(kin.channels(c.sidx, kf.suite)):
            c.kin.Cp[j, off] = 1.0
    axes = {
        c.sidx[j]: off + 2
        for j, (off, kind, _) in enumerate(kin.channels(c.sidx, kf.suite))
        if kind == "axis"
    }
    if set(range(3)) <= set(axes):
        c.kin.bias_at = [axes[0], axes[1], axes[2]]


def plant_at(c: SimpleNamespace, k: int) -> PlantParams:
    """The realization's plant at sample ``k`` (mass step, thrust decay)."""
    if c.events is None:
        return c.pv
    pv = c.pv
    return pv._replace(
        mass=pv.mass * mass_factor_np(k, c.events),
        k_thrust=pv.k_thrust * thrust_factor_np(k * c.dt, c.events),
    )


def init(c: SimpleNamespace, st: SimpleNamespace, y0: np.ndarray, xhat0: np.ndarray) -> None:
    """``s(0)``: measured positions and yaw, the estimate's velocities, zero biases; the IMU's turn-on state."""
    if c.kin is None:
        return
    s = np.zeros(c.kin.A.shape[0])
    for j, (off, kind, _) in enumerate(kin.channels(c.sidx, c.kin.suite)):
        s[off] = y0[j]
        if kind == "axis":
            s[off + 1] = xhat0[6 + c.sidx[j]]
    st.kin_s, st.imu_b, st.tilt = s, c.kin.bias0.copy(), c.kin.tilt0.copy()
    if c.kin.suite is not None:  # readings and inputs by sample, readings fused, held whitened innovations
        st.kin_y, st.kin_f, st.kin_u, st.kin_dR = [], [], [], []
        st.kin_m, st.kin_e, st.kin_fh = np.zeros(c.p, int), np.zeros(c.p), np.zeros(c.p, bool)
        st.kin_now = np.array(y0, float)  # the current-time estimate the loop reads
    st.att_q, st.att_b = None, np.zeros(3)  # the estimator starts from its first readings (imu at k = 0)


def residuals(
    c: SimpleNamespace, st: SimpleNamespace, y: np.ndarray, fresh: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Residual norms ``||W_k nu_{-k}||`` and the innovation ``nu`` (multi-rate: of the held whitened innovations,
    and the innovations of the readings of the horizon sample)."""
    if c.kin.suite is not None:
        return _residuals_multirate(c, st, y, fresh)
    nu = y - c.kin.C @ st.kin_s
    r = np.zeros(c.p)
    for k in range(c.p):
        keep = [j for j in range(c.p) if j != k]
        r[k] = np.linalg.norm(c.kin.W[k] @ nu[keep])
    return r, nu


def _residuals_multirate(c, st, y, fresh) -> tuple[np.ndarray, np.ndarray]:
    kc = c.kin
    st.kin_y.append(np.array(y, float))
    st.kin_f.append(np.ones(c.p, bool) if fresh is None else np.array(fresh, bool))
    k = len(st.kin_y) - 1
    y_h, f_h = np.zeros(c.p), np.zeros(c.p, bool)
    if k >= kc.delay:
        for j in range(c.p):
            arrived = k - (kc.delay - kc.lag[j])  # the sample sensor j's reading of the horizon arrived at
            y_h[j], f_h[j] = st.kin_y[arrived][j], st.kin_f[arrived][j]
    nu = np.where(f_h, y_h - kc.C @ st.kin_s, 0.0)
    st.kin_e = np.where(f_h, nu * kc.Sinv, st.kin_e)
    st.kin_m = st.kin_m + f_h
    r = np.array([np.linalg.norm(np.delete(st.kin_e, k_)) for k_ in range(c.p)])
    return r, nu


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``[w, x, y, z]``."""
    return np.concatenate(
        [[a[0] * b[0] - a[1:] @ b[1:]], a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])]
    )


def _qrot(q: np.ndarray) -> np.ndarray:
    """The rotation ``v -> q v q*`` as a matrix: ``(w^2 - |u|^2) I + 2 u u^T + 2 w [u]_x``."""
    w, u = q[0], q[1:]
    ux = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return (w * w - u @ u) * np.eye(3) + 2.0 * np.outer(u, u) + 2.0 * w * ux


def _wrap(a):
    return np.mod(a + math.pi, 2.0 * math.pi) - math.pi


def mahony_level(f_m: np.ndarray, psi_m: float) -> np.ndarray:
    """The estimator's start: the quaternion of yaw ``psi_m`` and the roll and pitch that put gravity on ``-f_m``."""
    theta = math.atan2(f_m[0], math.hypot(f_m[1], f_m[2]))
    phi = math.atan2(-f_m[1], -f_m[2])
    elem = lambda ang, i: np.insert(np.eye(3)[i] * math.sin(ang / 2), 0, math.cos(ang / 2))  # noqa: E731
    return _qmul(_qmul(elem(psi_m, 2), elem(theta, 1)), elem(phi, 0))


def mahony_update(P, q, b, omega_m, f_m, psi_m, dt, g, a_world=None):
    """One step of Mahony's filter as PX4's attitude_estimator_q (:mod:`lpvjax.sim.blocks.attitude`):
    ``(q, b)`` after the sample's gyro, accelerometer and yaw reading."""
    R = _qrot(q)
    spin = float(np.linalg.norm(omega_m))
    e_psi = _wrap(math.atan2(R[1, 0], R[0, 0]) - psi_m)
    k_b = R.T @ np.array([0.0, 0.0, 1.0])  # gravity (down) in body axes
    corr = R.T @ np.array([0.0, 0.0, -e_psi]) * P.w_mag * min(max(spin / SPIN_MAG, 1.0), 10.0)
    f = np.array(f_m, float)
    if a_world is not None and P.acc_comp:
        f = f - R.T @ a_world
    if P.acc_comp or (0.9 * g) ** 2 < f_m @ f_m < (1.1 * g) ** 2:
        corr = corr + P.w_acc * np.cross(k_b, f / np.linalg.norm(f))
    if spin < SPIN_BIAS:
        b = np.clip(b - P.w_bias * dt * corr, -P.bias_max, P.bias_max)
    q = q + dt * 0.5 * _qmul(q, np.concatenate([[0.0], omega_m - b + corr]))
    return q / np.linalg.norm(q), b


def _euler(R: np.ndarray) -> np.ndarray:
    return np.array(
        [math.atan2(R[1, 0], R[0, 0]), math.asin(min(1.0, max(-1.0, -R[2, 0]))), math.atan2(R[2, 1], R[2, 2])]
    )


def imu(
    c: SimpleNamespace,
    st: SimpleNamespace,
    x: np.ndarray,
    x_new: np.ndarray,
    k: int,
    g: float,
    psi_m: float = math.nan,
    faults=None,
):
    """The IMU over the step ``x -> x_new``: the filters' input ``[a_m, omega_m]``, the estimated attitude's
    change ``dR`` and the estimator's error (``None`` without it; ``psi_m``: its yaw reading).  ``faults``:
    ``fn(meas) -> meas`` adding the fault slots on the IMU's channels to its fault-free measurement."""
    kc = c.kin
    a = (x_new[6:9] - x[6:9]) / c.dt
    f_b = specific_force_np(a, x[3:6], g)
    meas = np.concatenate([f_b, x[9:12]]) + st.imu_b + kc.white * kc.nk[k, :6]
    if faults is not None:
        meas = faults(meas)
    gyro_bias = st.imu_b[3:].copy()
    st.imu_b = st.imu_b + kc.walk * kc.nk[k, 6:]
    w_m = (x_new[3] - x[3]) / c.dt + (meas[5] - x[11])
    g3 = np.array([0.0, 0.0, g])
    if kc.att is not None:
        if k == 0:
            st.att_q = mahony_level(meas[:3], psi_m)
            st.att_b = gyro_bias if kc.att.aligned else np.zeros(3)
        R_hat = _qrot(st.att_q)
        err = _wrap(_euler(R_hat) - x[3:6])
        st.att_q, st.att_b = mahony_update(kc.att, st.att_q, st.att_b, meas[3:], meas[:3], psi_m, c.dt, g, a)
        return np.concatenate([R_hat @ meas[:3] + g3, [w_m]]), _qrot(st.att_q) @ R_hat.T, err
    R_hat = rotation_np(x[3:6] + st.tilt)
    a_m = R_hat @ meas[:3] + g3
    st.tilt = kc.phi * st.tilt + kc.q * kc.ek[k]
    dR = rotation_np(x_new[3:6] + st.tilt) @ R_hat.T
    return np.concatenate([a_m, [w_m]]), dR, None


def update(
    c: SimpleNamespace, st: SimpleNamespace, nu: np.ndarray, k: int, u_m: np.ndarray, dR: np.ndarray
) -> None:
    """The filters' measurement update with ``nu``, the prediction with the IMU input ``u_m``, the bias turned by
    ``dR``."""
    kc = c.kin
    if kc.suite is not None:
        _update_multirate(c, st, nu, k, u_m, dR)
        return
    Kk = kc.K[min(k, len(kc.K) - 1)]
    post = st.kin_s + Kk @ nu
    st.kin_s = kc.A @ post + kc.B @ u_m
    if kc.bias_at is not None:  # the world-frame bias estimate turns with the estimated attitude
        st.kin_s[kc.bias_at] = dR @ st.kin_s[kc.bias_at]


def _update_multirate(c, st, nu, k, u_m, dR) -> None:
    """The multi-rate filters at the horizon ``h = k - D`` with the buffered input, then their current-time
    estimate at ``k + 1`` (the horizon's prior propagated through the inputs ``h + 1 .. k``)."""
    kc = c.kin
    st.kin_u.append(np.array(u_m, float))
    st.kin_dR.append(np.array(dR, float))
    if k >= kc.delay:
        u_h, dR_h = st.kin_u[k - kc.delay], st.kin_dR[k - kc.delay]
        Kk = np.stack([kc.K[min(max(st.kin_m[j] - 1, 0), len(kc.K) - 1)][:, j] for j in range(c.p)], axis=1)
        st.kin_s = kc.A @ (st.kin_s + Kk @ nu) + kc.B @ u_h
        if kc.bias_at is not None:
            st.kin_s[kc.bias_at] = dR_h @ st.kin_s[kc.bias_at]
    now = st.kin_s.copy()
    for j in range(max(k - kc.delay + 1, 0), k + 1):
        now = kc.A @ now + kc.B @ st.kin_u[j]
    st.kin_now = kc.Cp @ now
