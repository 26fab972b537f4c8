"""The equations of the NumPy reference (:mod:`lpvjax.sim.reference`), written again without the JAX code.

Eq. 3 and its RK4, the scheduling weights (Eq. 47), the heading-frame coordinate maps (paper-notes §15), the
fault signals (Eq. 33) and the supervisor's directional choice, each a plain NumPy function.
"""

from __future__ import annotations

import math

import numpy as np

from ..choices import Coordinates
from .blocks.plant import PlantParams, drag_acceleration_np
from .faults import BIAS, DRIFT, GAIN, INTERMITTENT, NONE, SINUSOID, STEP_SLACK, STUCK

__all__ = [
    "np_dynamics",
    "np_plant",
    "np_rk4",
    "np_scheduling",
    "np_to_design",
    "np_from_design",
    "np_to_physical",
    "np_to_design_input",
    "np_fault",
]


def np_dynamics(x: np.ndarray, u: np.ndarray, prm) -> np.ndarray:
    """Eq. 3 (paper-notes §1–2) in NumPy, state order of Eq. 1."""
    m, g, Ix, Iy, Iz, d = prm.mass, prm.g, prm.Ix, prm.Iy, prm.Iz, prm.arm
    psi, th, ph = x[3], x[4], x[5]
    p, q, r = x[9], x[10], x[11]
    cps, sps = math.cos(psi), math.sin(psi)
    cth, sth = math.cos(th), math.sin(th)
    cph, sph = math.cos(ph), math.sin(ph)
    u1 = u[0]
    return np.array(
        [
            x[6],
            x[7],
            x[8],
            (q * sph + r * cph) / cth,
            q * cph - r * sph,
            p + (q * sph + r * cph) * sth / cth,
            -(cph * cps * sth + sph * sps) * u1 / m,
            -(cph * sth * sps - cps * sph) * u1 / m,
            g - cth * cph * u1 / m,
            (Iy - Iz) / Ix * q * r + d / Ix * u[1],
            (Iz - Ix) / Iy * p * r + d / Iy * u[2],
            (Ix - Iy) / Iz * p * q + u[3] / Iz,
        ]
    )


class _Prm:
    """Table 1 attributes of one realization's plant (mass, Ix, Iy, Iz, arm) and gravity."""

    def __init__(self, pv: PlantParams, g: float) -> None:
        self.mass, self.Ix, self.Iy, self.Iz, self.arm = (
            float(v) for v in (pv.mass, pv.Ix, pv.Iy, pv.Iz, pv.arm)
        )
        self.g = g


def np_plant(x: np.ndarray, u: np.ndarray, pv: PlantParams, g: float, wind=None, rotor=None) -> np.ndarray:
    """The realization's plant: Eq. 3 with its parameters, thrust/torque coefficients and linear drag; with a
    ``wind`` the linear drag on the airspeed and the rotor drag (docs/disturbances.md)."""
    ue = np.asarray(u, float) * np.array([pv.k_thrust, pv.k_thrust, pv.k_thrust, pv.k_torque])
    dx = np_dynamics(x, ue, _Prm(pv, g))
    if wind is None:
        dx[6:9] -= pv.drag / pv.mass * x[6:9]
    else:
        assert rotor is not None, "a wind needs the rotor drag coefficients"
        dx[6:9] -= pv.drag / pv.mass * (x[6:9] - wind)
        dx[6:9] += drag_acceleration_np(x[6:9], wind, x[3:6], rotor)
    return dx


def np_rk4(x, u, dt, prm, extra, pv=None, wind=None, rotor=None):
    if pv is None:
        f = lambda z: np_dynamics(z, u, prm) + extra  # noqa: E731
    else:
        f = lambda z: np_plant(z, u, pv, prm.g, wind, rotor) + extra  # noqa: E731
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def np_scheduling(psi: float, verts: np.ndarray, sigma: float) -> np.ndarray:
    mu = np.array([math.exp(-0.5 * ((psi - v) / sigma) ** 2) for v in verts])
    if mu.sum() == 0.0:  # far from every vertex: fall back to the log-domain form
        a = -0.5 * ((psi - verts) / sigma) ** 2
        mu = np.exp(a - a.max())
    return mu / mu.sum()


def _S(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s], [s, -c]])


def np_to_design(x: np.ndarray, coords: str) -> np.ndarray:
    if coords == Coordinates.PAPER:
        return x.copy()
    S = _S(x[3])
    xi = x.copy()
    xi[4:6] = -S @ x[[4, 5]]
    xi[9:11] = -S @ x[[10, 9]]
    return xi


def np_from_design(xi: np.ndarray, coords: str) -> np.ndarray:
    if coords == Coordinates.PAPER:
        return xi.copy()
    S = _S(xi[3])
    x = xi.copy()
    x[4:6] = -S @ xi[4:6]
    qp = -S @ xi[9:11]
    x[10], x[9] = qp[0], qp[1]
    return x


def np_to_physical(mu: np.ndarray, psi: float, coords: str, prm) -> np.ndarray:
    if coords == Coordinates.PAPER:
        return mu.copy()
    ibar = 0.5 * (prm.Ix + prm.Iy)
    w = -_S(psi) @ mu[1:3] * (prm.arm / ibar)
    return np.array([mu[0], w[1] * prm.Ix / prm.arm, w[0] * prm.Iy / prm.arm, mu[3]])


def np_to_design_input(u: np.ndarray, psi: float, coords: str, prm) -> np.ndarray:
    if coords == Coordinates.PAPER:
        return u.copy()
    ibar = 0.5 * (prm.Ix + prm.Iy)
    v = -_S(psi) @ np.array([prm.arm / prm.Iy * u[2], prm.arm / prm.Ix * u[1]]) * (ibar / prm.arm)
    return np.array([u[0], v[0], v[1], u[3]])


def np_fault(typ, k, t, k_on, k_end, onset, a, freq, duty, y_s, stuck):
    """Fault signal of one slot (Eq. 33, table in :mod:`lpvjax.sim.faults`)."""
    if k < k_on:
        stuck = y_s
    if typ == NONE or not (k_on <= k < k_end):
        return 0.0, stuck
    tau = t - onset
    if typ == BIAS:
        return a, stuck
    if typ == DRIFT:
        return a * tau, stuck
    if typ == SINUSOID:
        return a * math.sin(2 * math.pi * freq * tau), stuck
    if typ == STUCK:
        return stuck - y_s, stuck
    if typ == GAIN:
        return a * y_s, stuck
    if typ == INTERMITTENT:
        ph = freq * tau
        return (a if ph - math.floor(ph) < duty else 0.0), stuck
    raise ValueError(typ)


def np_step_index(t: float, dt: float, K: int) -> int:
    if not math.isfinite(t):
        return K + 1
    return int(min(max(math.ceil(t / dt - STEP_SLACK), 0), K + 1))


def np_glr(early: np.ndarray, V: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> int:
    """The directional choice, written again: least squares of the normalized onset response on each
    normalized direction with a non-negative amplitude."""
    z = (early - mu) / sd
    errs = []
    for j in range(V.shape[1]):
        v = V[:, j] / sd
        a = max(float(z @ v), 0.0) / float(v @ v)
        errs.append(float(np.sum((z - a * v) ** 2)))
    return int(np.argmin(errs))
