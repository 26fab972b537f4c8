"""What a sensor fault leaves in the data: an upper bound on what any test of these sensors and this IMU can do.

With the IMU as the input of the translational and yaw kinematics (:mod:`lpvjax.design.kinematic`), a sensor
fault ``f`` (added to ``y``) reaches the data only through the measurements: the vehicle's motion, whatever the
closed loop makes of the fault, is measured by the IMU.  The innovations of the *optimal* filter of that model --
the joint Kalman filter with the full measurement covariance ``R`` (the paper's common disturbance ``d``
correlates the sensors), not the decoupled filters the residuals use -- are white with covariance ``S`` and a
sufficient statistic; a known fault signal shifts them by its *signature* ``nu_f``::

    nu_f,k = f_k - C e_k,      e_k+1 = A (e_k + K nu_f,k),      e_0 = 0          (deterministic error response)

and the log-likelihood ratio of "fault from onset k0" against "no fault" has the *matched-filter SNR*
``sqrt(sum_k nu_f,k^T S^-1 nu_f,k)`` (the distance between the two hypotheses in standard deviations).  No test
that does not know the onset can beat it: a detection probability ``P_D`` at a false-alarm probability ``alpha``
needs at least ``SNR >= z_(1-alpha) + z_(P_D)`` (about 2.3 + 1.6 = 3.9 for one test at 1 % and 95 %; more for a
test repeated over a flight).  :func:`fault_snr` computes it; :func:`drift_detectability` tabulates it for
drifts (ramps) on every sensor, the numbers quoted in ``docs/faults.md``.

**Multi-rate sensors** (a design's sensor suite, :func:`lpvjax.design.kinematic.suite_rows`): sensor ``j`` is read
every ``N_j`` samples, its reading ``L_j`` samples old when it arrives.  The optimal filter of such data is the
joint Kalman filter that, at each sample, updates with the sensors read then (the rows ``r_k`` of ``C`` and
``R``): its gains and innovation covariances are periodic with the period ``H = lcm(N_j)``
(:func:`periodic_joint_filter`: the Riccati recursion iterated over whole periods until it repeats), and the
signature recursion above runs with the gain and covariance of each sample's phase, on the readings of that
sample only.  The recursion is on the *measurement* clock (a reading counts at the sample it was taken); a
reading of sensor ``j`` is known ``L_j`` samples later, so the SNR of a fault on ``j`` at ``t`` after onset is the
measurement-clock SNR at ``t - L_j`` (exact when the faulted channel is decoupled from the sensors of other lags,
as the x, y, z and yaw channels are up to the paper's common ``d``).

**IMU faults** (an additive fault on the IMU's body-axis measurement ``y = [f_x, f_y, f_z, p, q, r]``,
:data:`IMU_CHANNELS`): the kinematic filters take ``a_m = R_hat f_m + g e3`` and the z gyro's yaw rate as their
input ``u = [a_x, a_y, a_z, omega_psi]``, so an IMU fault is an *input* fault ``u_f``: at hover with yaw ``psi``
a body-x accelerometer fault ``a`` enters as ``(cos psi, sin psi, 0, 0) a``, body y as ``(-sin psi, cos psi, 0,
0) a``, body z as ``(0, 0, 1, 0) a``, the z gyro as ``(0, 0, 0, 1) a`` (:func:`imu_direction`).  The filter predicts
with the faulted input, so its error ``e`` (estimate minus truth) gains ``B u_f``::

    nu_f,k = f_k - C e_k,      e_k+1 = A (e_k + K nu_f,k) + B u_f,k,      e_0 = 0

(``u_f,0`` acts over the step from the onset sample to the next: the first reading it moves is the next one;
:func:`fault_snr` with ``u``).  The x and y gyros do not enter this model: they act only through the attitude
estimate ``R_hat`` (a tilt error that rotates ``g`` into the horizontal input), which the model does not carry, so
their SNR is NaN here, not a number.  An accelerometer bias is indistinguishable in this model from the
world-frame acceleration error the filter carries as a state (``b``, a random walk), and a z-gyro bias from the
gyro bias state ``b_g``: the filter's bias state absorbs a constant input fault (``e -> e_inf = (I - F)^-1 B u_f``
with ``C e_inf = 0``, ``F = A (I - K C)``), so the innovation decays and the SNR of a step *saturates*, at
``sqrt(e_inf^T X e_inf)``, ``X = F^T X F + C^T S^-1 C`` (:func:`input_step_snr_limit`): only the transient the
bias estimate takes to follow the step is evidence, however long the test waits.  No test of these data detects
a bias below ``SNR_NEEDED / saturation`` (per unit bias) with ``P_D = 0.95`` at 1 %, whatever its window.  A
drift is followed with a lag (the bias state is a random walk, not a ramp): its innovation keeps a steady offset
and its SNR grows without bound.  The map is the hover one at a constant yaw (a turning vehicle rotates a body
bias in the world frame, which this bound does not model).  :func:`imu_fault_snr`, :func:`imu_bias_snr`,
:func:`imu_drift_snr` compute them per IMU channel; multi-rate, as :func:`bias_snr`: the smallest over onset
phases, a reading counting once it has arrived (the largest lag of the sensors the fault moves: exact when they
share it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from . import kinematic as kin

__all__ = [
    "joint_filter",
    "PeriodicFilter",
    "periodic_joint_filter",
    "fault_snr",
    "bias_snr",
    "drift_detectability",
    "SNR_NEEDED",
    "IMU_CHANNELS",
    "imu_direction",
    "imu_fault_snr",
    "imu_bias_snr",
    "imu_drift_snr",
    "input_step_snr_limit",
]

#: Matched-filter SNR one test needs for P_D = 0.95 at a false-alarm probability of 1 % (z_0.99 + z_0.95).
SNR_NEEDED = 2.326 + 1.645


def joint_filter(model: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The steady gain ``K`` and innovation covariance ``S`` of the joint Kalman filter (full ``R``)."""
    import scipy.linalg  # here: the design file imports this package, and --help loads no numerical library

    A, C, Q, R = model["A"], model["C"], model["Q"], model["R"]
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    S = C @ P @ C.T + R
    return P @ C.T @ np.linalg.inv(S), 0.5 * (S + S.T)


class PeriodicFilter(NamedTuple):
    """The joint Kalman filter of multi-rate readings, per phase ``h = 0 .. H-1`` of the reading schedule.

    ``reads (H, p)``: which sensors are read at phase ``h`` (every sensor at ``h = 0``); ``K (H, ns, p)``: the
    gain, zero in the columns of the sensors not read; ``S_inv (H, p, p)``: the inverse innovation covariance of
    the sensors read, zero elsewhere; ``P (H, ns, ns)``: the prior state covariance before the readings of
    phase ``h``; ``lag (p,)``: samples between a reading and its arrival."""

    reads: np.ndarray
    K: np.ndarray
    S_inv: np.ndarray
    P: np.ndarray
    lag: np.ndarray


def periodic_joint_filter(
    model: Mapping[str, np.ndarray],
    period: Sequence[int],
    lag: Sequence[int] | None = None,
    rtol: float = 1e-11,
    max_periods: int = 100_000,
) -> PeriodicFilter:
    """The periodic steady state of the joint Kalman filter (full ``R``) whose sensor ``j`` is read every
    ``period[j]`` samples (see the module docstring, "Multi-rate sensors").

    Raises
    ------
    ValueError
        A period below 1, or the recursion not repeating within ``max_periods`` periods.
    """
    import scipy.linalg

    A, C, Q, R = (np.asarray(model[k], float) for k in ("A", "C", "Q", "R"))
    ns, p = A.shape[0], C.shape[0]
    period = [int(n) for n in period]
    if len(period) != p or min(period) < 1:
        raise ValueError(f"period must hold {p} whole numbers >= 1, got {period}")
    H = math.lcm(*period)
    reads = np.array([[h % n == 0 for n in period] for h in range(H)])
    # start from the every-sample filter's prior: the multi-rate one is larger, and the recursion is monotone
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    K, S_inv, priors = np.zeros((H, ns, p)), np.zeros((H, p, p)), np.zeros((H, ns, ns))
    for _ in range(max_periods):
        P_start = P.copy()
        for h in range(H):
            priors[h] = P
            r = np.flatnonzero(reads[h])
            Cr = C[r]
            S = Cr @ P @ Cr.T + R[np.ix_(r, r)]
            Si = np.linalg.inv(0.5 * (S + S.T))
            Kh = P @ Cr.T @ Si
            K[h] = 0.0
            K[h][:, r] = Kh
            S_inv[h] = 0.0
            S_inv[h][np.ix_(r, r)] = Si
            P = A @ ((np.eye(ns) - Kh @ Cr) @ P) @ A.T + Q
            P = 0.5 * (P + P.T)
        if np.abs(P - P_start).max() <= rtol * max(float(np.abs(P).max()), 1e-300):
            break
    else:
        raise ValueError(f"the periodic Riccati recursion did not repeat within {max_periods} periods")
    lags = np.zeros(p, int) if lag is None else np.asarray([int(v) for v in lag])
    return PeriodicFilter(reads, K, S_inv, priors, lags)


def fault_snr(
    model: Mapping[str, np.ndarray],
    f: np.ndarray | None,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
    *,
    periodic: PeriodicFilter | None = None,
    phase: int = 0,
    u: np.ndarray | None = None,
) -> np.ndarray:
    """Cumulative matched-filter SNR ``(T,)`` of the additive sensor-fault signal ``f (T, p)`` (``f[0]`` at the
    onset) in the innovations of the filter ``(K, S)`` (default: :func:`joint_filter`, the bound).

    With ``periodic`` (:func:`periodic_joint_filter`), the multi-rate bound on the measurement clock: the onset at
    phase ``phase`` of the reading schedule, each sample's innovation only of the sensors read then.  The
    arrival lag is not applied here (:func:`bias_snr` applies it).

    ``u (T, 4)``: an additive fault on the filter's input ``[a_x, a_y, a_z, omega_psi]`` (``u[0]`` over the step
    from the onset sample to the next; module docstring, "IMU faults"), with or without ``f`` (``None``: no
    sensor fault)."""
    A, C = model["A"], model["C"]
    Bu = None  # the input fault's push on the error, per step
    if u is not None:
        B = np.asarray(model["B"], float)
        u = np.asarray(u, float)
        if u.ndim != 2 or u.shape[1] != B.shape[1]:
            raise ValueError(f"u must have shape (T, {B.shape[1]}), got {u.shape}")
        Bu = u @ B.T
        if f is None:
            f = np.zeros((len(u), C.shape[0]))
    if f is None:
        raise ValueError("fault_snr needs a sensor fault f, an input fault u, or both")
    f = np.asarray(f, float)
    if f.ndim != 2 or f.shape[1] != C.shape[0]:
        raise ValueError(f"f must have shape (T, {C.shape[0]}), got {f.shape}")
    if Bu is not None and len(Bu) != len(f):
        raise ValueError(f"u and f must cover the same samples, got {len(Bu)} and {len(f)}")
    if periodic is None:
        if K is None or S is None:
            K, S = joint_filter(model)
        Ks, Sis, masks = K[None], np.linalg.inv(S)[None], np.ones((1, C.shape[0]))
    else:
        Ks, Sis, masks = periodic.K, periodic.S_inv, periodic.reads.astype(float)
    H = len(Ks)
    e, acc, out = np.zeros(A.shape[0]), 0.0, np.empty(len(f))
    for k, fk in enumerate(f):
        h = (k + phase) % H
        nu = masks[h] * (fk - C @ e)
        acc += float(nu @ Sis[h] @ nu)
        out[k] = np.sqrt(acc)
        e = A @ (e + Ks[h] @ nu)
        if Bu is not None:
            e = e + Bu[k]
    return out


def bias_snr(
    model: Mapping[str, np.ndarray],
    n: int,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
    *,
    periodic: PeriodicFilter | None = None,
) -> np.ndarray:
    """``(p,)``: the bound SNR of a unit bias on each sensor over the ``n`` samples after its onset.

    Multi-rate (``periodic``): the onset's phase in the reading schedule is unknown, so the SNR is the smallest
    over the phases (the onset just after a reading), and a reading counts only once it has arrived (``lag``)."""
    p = model["C"].shape[0]
    out = np.empty(p)
    if periodic is None:
        if K is None or S is None:
            K, S = joint_filter(model)
        for j in range(p):
            f = np.zeros((n, p))
            f[:, j] = 1.0
            out[j] = fault_snr(model, f, K, S)[-1]
        return out
    A, C = model["A"], model["C"]
    H = len(periodic.K)
    masks = periodic.reads.astype(float)
    for j in range(p):
        m = n - int(periodic.lag[j])
        E, acc = np.zeros((H, A.shape[0])), np.zeros(H)  # one row per onset phase
        for k in range(max(m, 0)):
            h = (k + np.arange(H)) % H
            nu = masks[h] * (np.eye(p)[j] - E @ C.T)
            acc += np.einsum("hi,hij,hj->h", nu, periodic.S_inv[h], nu)
            E = (E + np.einsum("hij,hj->hi", periodic.K[h], nu)) @ A.T
        out[j] = math.sqrt(max(float(acc.min()), 0.0))
    return out


def drift_detectability(
    sensor_idx,
    Dd,
    r_phys,
    figures: Mapping[str, float] | None,
    rates: Sequence[float],
    times: Sequence[float],
    dt: float = kin.DESIGN_DT,
    names: Sequence[str] | None = None,
) -> list[dict]:
    """The bound SNR of a drift ``f = a (t - t_on)`` on each sensor, at each time after onset.

    Returns one row per sensor and rate: ``{"sensor", "rate", "snr_<t>s": ...}`` for each ``t`` in ``times``.
    """
    model = kin.discrete_model(sensor_idx, Dd, r_phys, kin.parse_figures(figures), dt)
    K, S = joint_filter(model)
    p = len(sensor_idx)
    n = int(round(max(times) / dt)) + 1
    t = np.arange(n) * dt
    rows = []
    for j in range(p):
        for a in rates:
            f = np.zeros((n, p))
            f[:, j] = a * t
            snr = fault_snr(model, f, K, S)
            row = {"sensor": names[j] if names is not None else j, "rate": float(a)}
            row.update({f"snr_{tt:g}s": float(snr[int(round(tt / dt))]) for tt in times})
            rows.append(row)
    return rows


#: The IMU's channels (body axes): specific force x, y, z (m/s^2), then rates p, q, r (rad/s).
IMU_CHANNELS = ("ax", "ay", "az", "gx", "gy", "gz")


def _imu_index(channel: int | str) -> int:
    if isinstance(channel, str):
        name = channel.removeprefix("imu.")
        if name not in IMU_CHANNELS:
            raise ValueError(f"unknown IMU channel {channel!r}; allowed {', '.join(IMU_CHANNELS)}")
        return IMU_CHANNELS.index(name)
    j = int(channel)
    if not 0 <= j < len(IMU_CHANNELS):
        raise ValueError(f"IMU channel index must be 0 .. {len(IMU_CHANNELS) - 1}, got {channel!r}")
    return j


def imu_direction(channel: int | str, yaw: float = 0.0) -> np.ndarray | None:
    """``(4,)``: how a unit fault on the body-axis IMU ``channel`` (index or name, ``"ax"`` or ``"imu.ax"``)
    enters the filter's world-frame input ``[a_x, a_y, a_z, omega_psi]`` at hover with yaw ``yaw`` (rad);
    ``None`` for the x and y gyros, which do not enter the model (module docstring, "IMU faults")."""
    j = _imu_index(channel)
    c, s = math.cos(yaw), math.sin(yaw)
    rows = {0: (c, s, 0.0, 0.0), 1: (-s, c, 0.0, 0.0), 2: (0.0, 0.0, 1.0, 0.0), 5: (0.0, 0.0, 0.0, 1.0)}
    return np.array(rows[j]) if j in rows else None


def imu_fault_snr(
    model: Mapping[str, np.ndarray],
    channel: int | str,
    signal: np.ndarray,
    yaw: float = 0.0,
    periodic: PeriodicFilter | None = None,
    *,
    phase: int = 0,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
) -> np.ndarray:
    """Cumulative bound SNR ``(T,)`` of the fault ``signal (T,)`` (``signal[0]`` at the onset, held over the step
    to the next sample) on the body-axis IMU ``channel`` at yaw ``yaw``: :func:`fault_snr` of the input fault
    ``signal x imu_direction(channel, yaw)`` (on the measurement clock, no arrival lag).  All NaN for the x and y
    gyros (not in the model)."""
    sig = np.asarray(signal, float).reshape(-1)
    d = imu_direction(channel, yaw)
    if d is None:
        return np.full(len(sig), np.nan)
    return fault_snr(model, None, K, S, periodic=periodic, phase=phase, u=np.outer(sig, d))


def _reached_sensors(model: Mapping[str, np.ndarray], d: np.ndarray) -> np.ndarray:
    """Sensors whose readings the input direction ``d`` moves (its states reachable through ``A``)."""
    A, B, C = model["A"], model["B"], model["C"]
    mask = np.abs(B @ d) > 0
    for _ in range(len(A)):
        mask = mask | (np.abs(A[:, mask]).sum(axis=1) > 0)
    return np.flatnonzero(np.abs(C[:, mask]).sum(axis=1) > 0)


def _imu_snr(
    model: Mapping[str, np.ndarray],
    signal: np.ndarray,
    yaw: float,
    periodic: PeriodicFilter | None,
    K: np.ndarray | None,
    S: np.ndarray | None,
) -> np.ndarray:
    """``(6,)``: the bound SNR of ``signal`` on each IMU channel over its samples (multi-rate: the smallest over
    onset phases, the readings that have arrived)."""
    n = len(signal)
    out = np.full(len(IMU_CHANNELS), np.nan)
    if periodic is None and (K is None or S is None):
        K, S = joint_filter(model)
    for j in range(len(IMU_CHANNELS)):
        d = imu_direction(j, yaw)
        if d is None:
            continue
        if periodic is None:
            out[j] = imu_fault_snr(model, j, signal, yaw, K=K, S=S)[-1] if n > 0 else 0.0
            continue
        seen = _reached_sensors(model, d)
        m = n - (int(periodic.lag[seen].max()) if len(seen) else 0)
        if m <= 0:
            out[j] = 0.0
            continue
        H = len(periodic.K)
        out[j] = min(float(imu_fault_snr(model, j, signal[:m], yaw, periodic, phase=h)[-1]) for h in range(H))
    return out


def imu_bias_snr(
    model: Mapping[str, np.ndarray],
    n: int,
    yaw: float = 0.0,
    periodic: PeriodicFilter | None = None,
    *,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
) -> np.ndarray:
    """``(6,)``: the bound SNR of a unit bias (m/s^2, rad/s) on each body-axis IMU channel
    (:data:`IMU_CHANNELS`) over the ``n`` samples after its onset, at yaw ``yaw``; NaN for the x and y gyros.

    Multi-rate (``periodic``), as :func:`bias_snr`: the smallest over the onset phases, a reading counting only
    once it has arrived (the largest lag of the sensors the fault moves).  It saturates as ``n`` grows (module
    docstring, "IMU faults"; :func:`input_step_snr_limit`)."""
    return _imu_snr(model, np.ones(max(int(n), 0)), yaw, periodic, K, S)


def imu_drift_snr(
    model: Mapping[str, np.ndarray],
    n: int,
    yaw: float = 0.0,
    periodic: PeriodicFilter | None = None,
    *,
    dt: float = kin.DESIGN_DT,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
) -> np.ndarray:
    """``(6,)``: as :func:`imu_bias_snr`, of a unit drift rate ``f = (t - t_on)`` (m/s^3, rad/s^2; ``dt`` the
    model's step) over the ``n`` samples after onset."""
    return _imu_snr(model, np.arange(max(int(n), 0)) * dt, yaw, periodic, K, S)


def input_step_snr_limit(
    model: Mapping[str, np.ndarray],
    u: np.ndarray,
    K: np.ndarray | None = None,
    S: np.ndarray | None = None,
) -> float:
    """The SNR a constant input fault ``u (4,)`` saturates to in the single-rate filter ``(K, S)`` (default:
    :func:`joint_filter`): ``sqrt(e_inf^T X e_inf)``, ``e_inf = (I - F)^-1 B u``, ``X = F^T X F + C^T S^-1 C``,
    ``F = A (I - K C)`` (module docstring, "IMU faults"); ``inf`` when the filter's states do not absorb it
    (``C e_inf != 0``: the innovation keeps a steady offset)."""
    import scipy.linalg

    A, B, C = model["A"], model["B"], model["C"]
    if K is None or S is None:
        K, S = joint_filter(model)
    F = A @ (np.eye(len(A)) - K @ C)
    e_inf = np.linalg.solve(np.eye(len(A)) - F, B @ np.asarray(u, float))
    # an absorbed fault leaves C e_inf at rounding level, one the states do not absorb an O(1) part of it
    if np.linalg.norm(C @ e_inf) > 1e-9 * np.linalg.norm(C, 2) * np.linalg.norm(e_inf):
        return math.inf
    Si = np.linalg.inv(S)
    X = scipy.linalg.solve_discrete_lyapunov(F.T, C.T @ Si @ C)
    return math.sqrt(max(float(e_inf @ X @ e_inf), 0.0))
