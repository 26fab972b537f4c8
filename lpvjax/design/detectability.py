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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from . import kinematic as kin

__all__ = ["joint_filter", "fault_snr", "drift_detectability", "SNR_NEEDED"]

#: Matched-filter SNR one test needs for P_D = 0.95 at a false-alarm probability of 1 % (z_0.99 + z_0.95).
SNR_NEEDED = 2.326 + 1.645


def joint_filter(model: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The steady gain ``K`` and innovation covariance ``S`` of the joint Kalman filter (full ``R``)."""
    import scipy.linalg  # here: the design file imports this package, and --help loads no numerical library

    A, C, Q, R = model["A"], model["C"], model["Q"], model["R"]
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    S = C @ P @ C.T + R
    return P @ C.T @ np.linalg.inv(S), 0.5 * (S + S.T)


def fault_snr(
    model: Mapping[str, np.ndarray], f: np.ndarray, K: np.ndarray | None = None, S: np.ndarray | None = None
) -> np.ndarray:
    """Cumulative matched-filter SNR ``(T,)`` of the additive sensor-fault signal ``f (T, p)`` (``f[0]`` at the
    onset) in the innovations of the filter ``(K, S)`` (default: :func:`joint_filter`, the bound)."""
    A, C = model["A"], model["C"]
    if K is None or S is None:
        K, S = joint_filter(model)
    f = np.asarray(f, float)
    if f.ndim != 2 or f.shape[1] != C.shape[0]:
        raise ValueError(f"f must have shape (T, {C.shape[0]}), got {f.shape}")
    Si = np.linalg.inv(S)
    e, acc, out = np.zeros(A.shape[0]), 0.0, np.empty(len(f))
    for k, fk in enumerate(f):
        nu = fk - C @ e
        acc += float(nu @ Si @ nu)
        out[k] = np.sqrt(acc)
        e = A @ (e + K @ nu)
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
