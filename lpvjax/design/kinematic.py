"""IMU-driven kinematic residual generator: the design of its discrete Kalman filters (NumPy, SciPy).

The paper's observers predict the translational motion from the thrust model ``-R e3 u1 / m + g e3``; a mass or
thrust-coefficient error and every wind force are then unmodelled accelerations that the slow observers integrate
into their residuals.  PX4 EKF2 and ArduPilot EKF3 instead take the accelerometer's specific force as the *input*
of the translational model: the model then carries no mass, thrust or drag term.  This module designs that
generator, one decoupled filter per sensor, in discrete time at the simulator's step ``dt``:

* a position sensor ``j`` on axis ``i`` (x, y or z): states ``[p, v, b]`` (position, velocity, the world-frame
  acceleration error -- accelerometer bias and the tilt error's ``g dtheta``, a random walk)::

      p+ = p + dt v + dt^2/2 (a_m - b),   v+ = v + dt (a_m - b),   b+ = b + w_b,      y_j = p + n_j

  with ``a_m = R_hat (f_m) + g e3`` the measured specific force rotated by the *estimated* attitude;
* the yaw sensor: ``[psi, b_g]``, ``psi+ = psi + dt (omega_m - b_g)``, ``b_g+ = b_g + w_g`` with the gyro's yaw
  rate ``omega_m`` (small-angle map of the z gyro).

Noise model of the design (:data:`DEFAULT_FIGURES`; the IMU figures are PX4 SITL's defaults, see
:mod:`lpvjax.sim.blocks.imu`): accelerometer white noise ``N_a`` (m/s^2/sqrt(Hz), per-sample std ``N_a / sqrt(dt)``), bias
random walk ``B_a`` plus the tilt error's Gauss-Markov increments ``g sigma_tilt sqrt(1 - exp(-2 dt / tau))``; the
paper's disturbance ``d`` (std ``d_std``) on the sensors through ``D_d`` and on the position derivative through
``R`` (``R = e1``: the x position); an independent sensor-noise floor ``sensor_noise``.  The gains are the
time-varying Kalman gains from the prior ``P_0`` (:func:`gain_table`) until they reach the steady state of the
discrete algebraic Riccati equation (DARE), which they keep.

Residuals in the GOS format (Eq. 34-35 of the paper's bank): member ``k`` reads every sensor but ``k``; its
residual is the whitened innovation ``r^k = S_k^{-1/2} nu_{-k}``, ``S_k`` the steady innovation covariance of the
other sensors (``S = C P_e C^T + sigma_d^2 D_d D_d^T + sensor_noise^2 I``, :func:`whitening`: the common disturbance
``d`` makes the sensors' noises correlated, and the whitening removes its common mode as the paper's projector
``W`` does).
The incidence matrix is the paper's (zero diagonal); a bias ``b`` on sensor ``j`` makes residual ``k`` jump by
``||W_k e_j|| |b|`` at onset (the prior does not see the fault yet): :func:`directions`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..choices import Residuals, values
from ..errors import ConfigError

__all__ = [
    "RESIDUALS",
    "DEFAULT_FIGURES",
    "FIGURE_NAMES",
    "parse_figures",
    "channels",
    "discrete_model",
    "gain_table",
    "steady_state",
    "error_covariance",
    "whitening",
    "directions",
    "KinematicFilter",
    "design_filter",
    "DESIGN_DT",
    "figures_from",
]

#: Residual generators of a design: the paper's LPV bank, or the IMU-driven kinematic filters of this module.
RESIDUALS = values(Residuals)
_DEG = math.pi / 180.0
#: Design figures (SI units).  IMU: PX4 SITL's ADIS16448 defaults (lpvjax.sim.blocks.imu); tilt error, initial
#: uncertainty and sensor-noise floor: project choices (docs/robust.md); d_std: the paper's d, uniform in +-0.5.
DEFAULT_FIGURES: dict[str, float] = {
    "accel_noise": 4.0e-3,
    "accel_bias_walk": 6.0e-3,
    "accel_bias0": 0.196,
    "gyro_noise": 2.0 * 35.0 / 3600.0 * _DEG,
    "gyro_bias_walk": 2.0 * 4.0 / 3600.0 * _DEG,
    "gyro_bias0": 0.5 * _DEG,
    "tilt_std": 0.3 * _DEG,
    "tilt_tau": 30.0,
    "d_std": 0.5 / math.sqrt(3.0),
    "sensor_noise": 0.01,
    "p0_std": 1.0,
    "v0_std": 0.5,
}
FIGURE_NAMES = tuple(DEFAULT_FIGURES)
_G = 9.81
#: Gain tables stop when the gain is this close (relative) to the steady gain, or at this many steps (60 s at
#: 0.01 s; the bias states converge slowly, the last gain is within ~2e-4 of the steady one and is kept).
CONVERGED_RTOL, MAX_TABLE = 1e-6, 6000


def parse_figures(obj: Mapping[str, Any] | None, field: str = "kinematic") -> dict[str, float]:
    """The design figures: :data:`DEFAULT_FIGURES` with the given overrides (each finite, ``> 0``)."""
    out = dict(DEFAULT_FIGURES)
    for k, v in dict(obj or {}).items():
        if k not in DEFAULT_FIGURES:
            raise ConfigError(f"{field}: unknown figure {k!r}; allowed {', '.join(FIGURE_NAMES)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{field}.{k} must be a finite number > 0, got {v!r}")
        out[k] = float(v)
    return out


def channels(sensor_idx) -> list[tuple[int, str, int]]:
    """Per sensor ``(first state, kind, size)``: ``"axis"`` (3 states) for x, y, z positions, ``"yaw"`` (2)."""
    out, off = [], 0
    for j, i in enumerate(int(s) for s in sensor_idx):
        if i in (0, 1, 2):
            out.append((off, "axis", 3))
            off += 3
        elif i == 3:
            out.append((off, "yaw", 2))
            off += 2
        else:
            raise ConfigError(
                f"residuals = 'imu': sensor {j} measures state {i}; the kinematic filters need "
                "position (x0, y0, z0) and yaw (psi) sensors only; use residuals = 'paper'"
            )
    return out


def discrete_model(sensor_idx, Dd, r_phys, figures: Mapping[str, float], dt: float) -> dict[str, np.ndarray]:
    """The block-diagonal discrete model: ``A, B`` (input ``[a_x, a_y, a_z, omega_psi]``), ``C``, ``Q``, ``R``."""
    ch = channels(sensor_idx)
    ns, p = sum(c[2] for c in ch), len(ch)
    A, B, C, Q = np.zeros((ns, ns)), np.zeros((ns, 4)), np.zeros((p, ns)), np.zeros((ns, ns))
    f = figures
    phi = math.exp(-dt / f["tilt_tau"])
    tilt_inc = (_G * f["tilt_std"]) ** 2 * (1.0 - phi**2)
    d_var = f["d_std"] ** 2
    Dd = np.asarray(Dd, float).reshape(p)
    r_phys = np.asarray(r_phys, float).reshape(-1)
    for j, ((o, kind, _size), i) in enumerate(zip(ch, (int(s) for s in sensor_idx))):
        C[j, o] = 1.0
        if kind == "axis":
            A[o : o + 3, o : o + 3] = [[1.0, dt, -dt * dt / 2], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]]
            B[o : o + 2, i] = [dt * dt / 2, dt]
            g = np.array([dt * dt / 2, dt])
            Q[o : o + 2, o : o + 2] = np.outer(g, g) * f["accel_noise"] ** 2 / dt
            Q[o, o] += (dt * r_phys[i]) ** 2 * d_var  # the paper's R d on the position derivative
            Q[o + 2, o + 2] = f["accel_bias_walk"] ** 2 * dt + tilt_inc
        else:
            A[o : o + 2, o : o + 2] = [[1.0, -dt], [0.0, 1.0]]
            B[o, 3] = dt
            Q[o, o] = dt * f["gyro_noise"] ** 2 + (dt * r_phys[i]) ** 2 * d_var
            Q[o + 1, o + 1] = f["gyro_bias_walk"] ** 2 * dt
    R = d_var * np.outer(Dd, Dd) + f["sensor_noise"] ** 2 * np.eye(p)
    return {"A": A, "B": B, "C": C, "Q": Q, "R": R}


def _prior0(sensor_idx, figures: Mapping[str, float]) -> np.ndarray:
    f, diag = figures, []
    for _, kind, _ in channels(sensor_idx):
        if kind == "axis":
            diag += [f["p0_std"] ** 2, f["v0_std"] ** 2, f["accel_bias0"] ** 2 + (_G * f["tilt_std"]) ** 2]
        else:
            diag += [f["p0_std"] ** 2, f["gyro_bias0"] ** 2]
    return np.diag(diag)


def steady_state(model: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Steady prior covariance ``P`` (DARE, one per channel: the filters are decoupled, each reads its own sensor
    with the variance ``R_jj``) and gain ``K = P C^T (C P C^T + R_d)^{-1}``, ``R_d`` the diagonal of ``R``."""
    import scipy.linalg  # here: the design file imports this module, and --help loads no numerical library

    A, C, Q = model["A"], model["C"], model["Q"]
    Rd = np.diag(np.diag(model["R"]))
    P = np.zeros_like(A)
    for j in range(C.shape[0]):
        b = np.flatnonzero(_channel_mask(A, C, j))
        # an intp array matches ix_'s _HasDType overload; pyright misses it when it checks the whole package
        bb = np.ix_(b, b)  # pyright: ignore[reportCallIssue]
        P[bb] = scipy.linalg.solve_discrete_are(A[bb].T, C[j : j + 1, b].T, Q[bb], Rd[j : j + 1, j : j + 1])
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rd)
    return P, K


def _channel_mask(A: np.ndarray, C: np.ndarray, j: int) -> np.ndarray:
    """States of sensor ``j``'s channel: those reachable from its measured state through ``A`` (one block)."""
    mask = C[j] != 0
    for _ in range(len(A)):
        mask = mask | (np.abs(A[:, mask]).sum(axis=1) > 0) | (np.abs(A[mask]).sum(axis=0) > 0)
    return mask


def gain_table(
    model: Mapping[str, np.ndarray], P0: np.ndarray, K_ss: np.ndarray, max_steps: int = MAX_TABLE
) -> np.ndarray:
    """Time-varying Kalman gains ``K_k (Kc, ns, p)`` from the prior ``P0`` until they reach ``K_ss``."""
    A, C, Q = model["A"], model["C"], model["Q"]
    Rd = np.diag(np.diag(model["R"]))
    P, out = P0.copy(), []
    scale = max(float(np.abs(K_ss).max()), 1e-300)
    for _ in range(max_steps):
        K = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rd)
        out.append(K)
        if np.abs(K - K_ss).max() <= CONVERGED_RTOL * scale:
            break
        Pp = (np.eye(len(P)) - K @ C) @ P
        P = A @ Pp @ A.T + Q
        P = 0.5 * (P + P.T)
    return np.stack(out)


def error_covariance(model: Mapping[str, np.ndarray], K: np.ndarray) -> np.ndarray:
    """Steady covariance of the prior error ``e = s_hat - s`` of the filters with gain ``K`` under the full
    (correlated) ``R``: ``P = F P F^T + A K R K^T A^T + Q``, ``F = A (I - K C)`` (a discrete Lyapunov equation:
    the common ``d`` correlates the channels' errors, which the per-channel DARE does not see)."""
    import scipy.linalg

    A, C, Q, R = model["A"], model["C"], model["Q"], model["R"]
    F = A @ (np.eye(len(A)) - K @ C)
    return scipy.linalg.solve_discrete_lyapunov(F, A @ K @ R @ K.T @ A.T + Q)


def whitening(model: Mapping[str, np.ndarray], K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Innovation covariance ``S = C P_e C^T + R`` (``P_e`` of :func:`error_covariance`) and every member's
    whitening ``W (p, p-1, p-1)`` (``S_k^{-1/2}``, ``S_k`` the other sensors' block)."""
    C, R = model["C"], model["R"]
    S = C @ error_covariance(model, K) @ C.T + R
    S = 0.5 * (S + S.T)
    p = len(S)
    W = np.zeros((p, p - 1, p - 1))
    for k in range(p):
        keep = [j for j in range(p) if j != k]
        w, V = np.linalg.eigh(S[np.ix_(keep, keep)])
        W[k] = V @ np.diag(w**-0.5) @ V.T
    return S, W


def directions(W: np.ndarray) -> np.ndarray:
    """``V (p, p)``: jump of residual ``k`` at a unit bias on sensor ``j`` (``||W_k e_j||``, zero diagonal)."""
    p = W.shape[0]
    V = np.zeros((p, p))
    for k in range(p):
        keep = [j for j in range(p) if j != k]
        for col, j in enumerate(keep):
            V[k, j] = float(np.linalg.norm(W[k][:, col]))
    return V


class KinematicFilter(dict):
    """The designed filter: ``A, B, C, Q, R`` (:func:`discrete_model`), ``P`` and ``K_ss`` (steady), ``K``
    (gain table), ``S`` and ``W`` (whitening), ``dt``."""


def design_filter(sensor_idx, Dd, r_phys, figures: Mapping[str, float] | None, dt: float) -> KinematicFilter:
    """Design the kinematic filters at the step ``dt`` (see the module docstring).

    Memoized on its (hashable) inputs: the gain table's Riccati recursion takes ~0.7 s, and a sweep prepares the
    same design at the same step for every point.  The arrays returned are read-only (shared between callers).
    """
    f = parse_figures(figures)
    key = (
        tuple(int(i) for i in sensor_idx),
        tuple(float(v) for v in np.ravel(Dd)),
        tuple(float(v) for v in np.ravel(r_phys)),
        tuple(sorted(f.items())),
        float(dt),
    )
    return _design_filter(*key)


@functools.lru_cache(maxsize=16)
def _design_filter(sensor_idx, Dd, r_phys, figure_items, dt) -> KinematicFilter:
    f = dict(figure_items)
    model = discrete_model(sensor_idx, Dd, r_phys, f, dt)
    P, K_ss = steady_state(model)
    table = gain_table(model, _prior0(sensor_idx, f), K_ss)
    S, W = whitening(model, K_ss)
    out = KinematicFilter(model, P=P, K_ss=K_ss, K=table, S=S, W=W, dt=dt)
    for v in out.values():
        if isinstance(v, np.ndarray):
            v.flags.writeable = False
    return out


#: Step (s) at which a design stores its kinematic filter (the simulator's default; a run at another step
#: recomputes the gains at its own step, and keeps the stored whitening ``W``).
DESIGN_DT = 0.01


def figures_from(values) -> dict[str, float]:
    """The design figures of their stored vector (:data:`FIGURE_NAMES` order)."""
    v = np.asarray(values, float).reshape(-1)
    if v.shape != (len(FIGURE_NAMES),):
        raise ConfigError(
            f"kinematic_figures has {v.size} values, expected {len(FIGURE_NAMES)} ({', '.join(FIGURE_NAMES)})"
        )
    return dict(zip(FIGURE_NAMES, (float(x) for x in v)))
