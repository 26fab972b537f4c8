"""A simulated flight as a flight log's record (:class:`lpvjax.logs.Flight`), so that it can be written as ULog or
DataFlash (:func:`lpvjax.logs.write_ulog`) and replayed (:mod:`lpvjax.replay`) like a recorded one.

From the traces of one realization (:func:`lpvjax.sim.driver.simulate_traces`) at the loop's step ``dt``:

* the IMU, at every sample ``k``: the specific force ``f_k = R_k^T (a_m,k - g e3)`` and the body rates
  ``(0, 0, omega_m,k cos(theta_k) / cos(phi_k))`` (the plant's attitude is ``(psi, theta, phi)``), ``(a_m, omega_m)`` the filters' input (``u_m``) and
  ``R_k`` the attitude the filters rotate with; so a replay computes the input the loop's filters read;
* the attitude at every sample: ``R_k = R(att_k)`` of the true attitude.  The loop's filters rotate with the
  *estimated* attitude; the two are the same when the scenario's attitude error is off (``[imu] tilt_std =
  0``, the assumed estimator), and only then is the record the loop's exact input;
* the GNSS fixes and the heading at their arrivals: sensor ``j``'s reading taken at ``k = m N_j`` arrives at
  ``k + L_j`` (``N, L``: the loop's ``kin_timing``) and is the value the GNSS and compass blocks hold then (their
  traces ``gnss`` and ``compass``: the loop's ``y`` is the filters' current-time estimate); the GNSS velocity is
  the true one at the fix's measurement;
* the in-air window: the whole flight.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..logs.flight import AttitudeStream, Flight, GnssStream, HeadingStream, ImuStream, Source
from ..logs.frames import quaternion_from_euler, wrap_angle
from .blocks.plant import rotation_np

__all__ = ["flight_from_traces"]


def flight_from_traces(
    traces: dict[str, np.ndarray],
    index: int,
    sensor_idx,
    timing: tuple[tuple[int, int], ...],
    dt: float,
    gravity: float,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Flight:
    """Realization ``index`` of ``traces`` as a :class:`~lpvjax.logs.Flight` (module docstring).

    ``sensor_idx``: the state each sensor measures (0, 1, 2: north, east, down positions; 3: yaw); ``timing``:
    per sensor ``(N, L)`` samples between readings and of the lag (the plan's ``cfg.kin_timing``).
    """
    missing = [k for k in ("x", "u_m", "gnss") if k not in traces]
    if missing:
        raise ValueError(
            f"the traces have no {missing}: fly a scenario with a [gnss] table and the imu residuals"
        )
    x, u_m, held = (np.asarray(traces[k][index], float) for k in ("x", "u_m", "gnss"))
    K = x.shape[0]
    t = np.arange(K) * dt
    att = x[:, 3:6]
    R = np.stack([rotation_np(a) for a in att])  # body to world, (K, 3, 3)
    f = np.einsum("kji,kj->ki", R, u_m[:, :3] - np.array([0.0, 0.0, gravity]))
    gyro = np.zeros((K, 3))
    gyro[:, 2] = u_m[:, 3] * np.cos(att[:, 1]) / np.cos(att[:, 2])
    q = quaternion_from_euler(att[:, 2], att[:, 1], att[:, 0])
    sidx = [int(i) for i in sensor_idx]
    gnss_cols = [j for j, i in enumerate(sidx) if i in (0, 1, 2)]
    if len(gnss_cols) != 3:
        raise ValueError("a log's GNSS has north, east and down: the design needs the x, y and z sensors")
    N, L = timing[gnss_cols[0]]
    arrive = np.arange(0, K - L, N) + L
    pos = np.empty((len(arrive), 3))
    for c, j in enumerate(gnss_cols):  # the block's columns: its covered sensors in y's order
        pos[:, sidx[j]] = held[arrive, c]
    vel = x[arrive - L, 6:9]
    streams: dict[str, Any] = {}
    yaw_cols = [j for j, i in enumerate(sidx) if i == 3]
    if yaw_cols and "compass" in traces:
        Nh, Lh = timing[yaw_cols[0]]
        ah = np.arange(0, K - Lh, Nh) + Lh
        streams["heading"] = HeadingStream(t[ah], wrap_angle(np.asarray(traces["compass"][index], float)[ah]))
    return Flight(
        imu=(ImuStream(t, f, gyro, name="imu0"),),
        gnss=GnssStream(t[arrive], pos, origin, vel),
        attitude=AttitudeStream(t, q),
        in_air=(float(t[0]), float(t[-1])),
        source=Source("", vehicle="lpvjax simulation"),
        meta={"gravity": float(gravity), "dt": float(dt)},
        **streams,
    )
