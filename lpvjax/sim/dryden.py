"""Dryden turbulence (MIL-F-8785C low altitude): intensities, scale lengths, the exact discrete shaping filters.

Host side (NumPy): the MIL-F-8785C (and MIL-HDBK-1797) low-altitude forms, ``h`` the altitude in **feet** and
``W20`` the wind speed at 20 ft in the unit of the intensities (knots here, converted to m/s):

* scale lengths ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` (ft), valid for 10 ft <= h <= 1000 ft;
* intensities ``sigma_w = 0.1 W20``, ``sigma_u / sigma_w = sigma_v / sigma_w = 1 / (0.177 + 0.000823 h)^0.4``;
* presets (MIL-F-8785C, Fig. 11 at low altitude): light ``W20 = 15 kt``, moderate 30 kt, severe 45 kt.

Units: 1 ft = 0.3048 m, 1 kt = 1852/3600 m/s.  At h = 10 m (32.8 ft), light: ``sigma_u = sigma_v = 1.457 m/s``,
``sigma_w = 0.772 m/s``, ``L_u = L_v = 67.3 m``, ``L_w = 10 m``.

Spectra (frozen turbulence advected past the vehicle at the speed ``V``; ``Phi(omega)`` one-sided, ``omega`` in
rad/s, ``int_0^inf Phi = sigma^2``) and their shaping filters, driven by white noise of one-sided spectrum 1::

    u:    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
    v, w: H(s)   = sigma sqrt(L / (pi V)) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2

with autocorrelations ``R_u(tau) = sigma^2 exp(-V tau / L)`` and
``R_{v,w}(tau) = sigma^2 (1 - V tau / (2 L)) exp(-V tau / L)``.

Exact discretization at ``dt`` (zero approximation: the discrete output has exactly these autocorrelations at
the lags ``k dt``), in coordinates whose stationary covariance is the identity, with ``e = V dt / L``:

* u: ``x' = exp(-e) x + sqrt(1 - exp(-2 e)) n``, output ``sigma_u x``;
* v, w: the state ``[x1, x2]`` of the controllable canonical form scaled by its stationary standard deviations
  gives ``Phi = exp(-e) [[1 + e, e], [-e, 1 - e]]`` and the output ``(sigma / 2) (x1 + sqrt(3) x2)``;
  the discrete noise covariance is ``Q = I - Phi Phi^T`` (the stationary covariance is invariant:
  ``P = Phi P Phi^T + Q`` with ``P = I``; equal to Van Loan's integral, checked in the tests), computed without
  cancellation (``Q_11 = exp(-2e) (e^{2e} - 1 - 2e - 2e^2)`` is ``O(e^3)``: a series for small ``e``), and
  ``Gamma`` its lower Cholesky factor.

The five states (u; v1, v2; w1, w2) form one block-diagonal ``x_{k+1} = Phi x_k + Gamma n_k`` with
``n_k ~ N(0, I_5)`` and ``x_0 = n_0`` (stationary from the first sample), output ``C x`` in the wind axes
(along-wind, cross-wind, vertical, z down).  The wind of the world frame (``x``, ``y`` horizontal, ``z`` down)
rotates the along/cross components by the mean-wind direction ``chi`` (the heading the wind blows *toward*,
from ``+x`` toward ``+y``) and adds the mean wind: ``w = [c (U + u) - s v, s (U + u) + c v, w]``,
``c, s = cos chi, sin chi`` (MIL-F-8785C: at low altitude the turbulence axes are aligned with the mean wind).

JAX side: :func:`init`, :func:`output`, :func:`update` for ONE realization, every parameter an array
(:class:`DrydenParams`), so turbulence levels, mean winds and scale lengths are traced and never recompile.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConfigError

__all__ = [
    "FT",
    "KT",
    "PRESETS",
    "ALTITUDE_RANGE",
    "N_STATES",
    "DrydenParams",
    "low_altitude",
    "filter_matrices",
    "dryden_params",
    "autocorrelation",
    "init",
    "output",
    "update",
    "sequence",
    "reference_sequence",
]

#: Metres per foot and metres per second per knot.
FT = 0.3048
KT = 1852.0 / 3600.0
#: MIL-F-8785C low-altitude turbulence presets: the wind speed at 20 ft, W20 (kt).
PRESETS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Altitudes (m) of the low-altitude forms: 10 ft to 1000 ft.
ALTITUDE_RANGE = (10.0 * FT, 1000.0 * FT)
#: States of the three shaping filters (u: 1, v: 2, w: 2).
N_STATES = 5
_SQRT3 = math.sqrt(3.0)


class DrydenParams(NamedTuple):
    """One realization's turbulence (batched over realizations on the host: a leading axis on every field)."""

    Phi: Any  # (5, 5) state transition, block-diagonal u | v | w
    Gamma: Any  # (5, 5) lower Cholesky factor of the discrete noise covariance
    C: Any  # (3, 5) output in the wind axes (along, cross, vertical), m/s
    heading: Any  # (2,) cos chi, sin chi of the mean-wind direction chi
    mean: Any  # () mean wind speed U (m/s)


def low_altitude(w20_kt: float, altitude_m: float, field: str = "wind") -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude intensities ``(sigma_u, sigma_v, sigma_w)`` (m/s) and scale lengths (m).

    Parameters
    ----------
    w20_kt : float
        Wind speed at 20 ft (kt): 15 light, 30 moderate, 45 severe (:data:`PRESETS`).
    altitude_m : float
        Altitude above ground (m), within :data:`ALTITUDE_RANGE`.
    field : str
        The table the errors name.

    Raises
    ------
    ConfigError
        An altitude outside 10 ft .. 1000 ft, or a negative ``w20``.
    """
    lo, hi = ALTITUDE_RANGE
    if not lo - 1e-12 <= altitude_m <= hi + 1e-12:
        raise ConfigError(
            f"{field}.altitude must be in [{lo:.3f}, {hi:.1f}] m (MIL-F-8785C low altitude, 10 ft to "
            f"1000 ft), got {altitude_m}; give sigma and length instead outside it"
        )
    if not w20_kt >= 0:
        raise ConfigError(f"{field}.w20 must be >= 0 kt, got {w20_kt}")
    h = altitude_m / FT  # ft
    base = 0.177 + 0.000823 * h
    L_uv = h / base**1.2  # ft
    sigma_w = 0.1 * w20_kt * KT  # m/s
    sigma_uv = sigma_w / base**0.4
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([L_uv, L_uv, h]) * FT


def _r3(x: np.ndarray) -> np.ndarray:
    """``e^x - 1 - x - x^2/2`` without cancellation (series below 1: 30 terms, relative error < 1e-16)."""
    x = np.asarray(x, float)
    small = x < 1.0
    xs = np.where(small, x, 0.0)
    term = xs**3 / 6.0
    s = term.copy()
    for n in range(4, 34):
        term = term * xs / n
        s = s + term
    direct = np.expm1(x) - x - 0.5 * x * x
    return np.where(small, s, direct)


def filter_matrices(sigma: np.ndarray, length: np.ndarray, speed: np.ndarray, dt: float):
    """``(Phi, Gamma, C)`` of the exact discrete filters (module docstring) for ``n`` realizations.

    Parameters
    ----------
    sigma, length : array, shape (n, 3)
        Intensities (m/s) and scale lengths (m) of u, v, w.
    speed : array, shape (n,)
        Advection speed ``V`` (m/s, > 0: the floored mean wind, :func:`lpvjax.sim.wind.effective_speed`).
    dt : float
        Sample time (s).

    Returns
    -------
    Phi, Gamma : array, shape (n, 5, 5)
    C : array, shape (n, 3, 5)
    """
    sigma = np.atleast_2d(np.asarray(sigma, float))
    length = np.atleast_2d(np.asarray(length, float))
    speed = np.atleast_1d(np.asarray(speed, float))
    n = speed.shape[0]
    e = speed[:, None] * dt / length  # (n, 3): V dt / L per axis
    Phi = np.zeros((n, N_STATES, N_STATES))
    Gam = np.zeros((n, N_STATES, N_STATES))
    C = np.zeros((n, 3, N_STATES))
    # u, first order: phi = exp(-e), q = sqrt(1 - phi^2)
    Phi[:, 0, 0] = np.exp(-e[:, 0])
    Gam[:, 0, 0] = np.sqrt(-np.expm1(-2.0 * e[:, 0]))
    C[:, 0, 0] = sigma[:, 0]
    for axis, j in ((1, 1), (2, 3)):  # v: states 1-2, w: states 3-4
        ea = e[:, axis]
        ex = np.exp(-ea)
        Phi[:, j, j], Phi[:, j, j + 1] = ex * (1.0 + ea), ex * ea
        Phi[:, j + 1, j], Phi[:, j + 1, j + 1] = -ex * ea, ex * (1.0 - ea)
        x = 2.0 * ea
        ex2 = np.exp(-x)
        r3 = _r3(x)
        q11 = ex2 * r3  # 1 - e^{-2e} (1 + 2e + 2e^2)
        q12 = ex2 * 0.5 * x * x  # 2 e^2 e^{-2e}
        l11 = np.sqrt(q11)
        l21 = q12 / l11
        # with q22 = e^{-x} (2x + r3) = 1 - e^{-2e} (1 - 2e + 2e^2):
        # q22 - q12^2 / q11 = e^{-x} (2x + r3 - x^4 / (4 r3)): about x / 2, no cancellation
        l22 = np.sqrt(ex2 * (2.0 * x + r3 - 0.25 * x**4 / r3))
        Gam[:, j, j], Gam[:, j + 1, j], Gam[:, j + 1, j + 1] = l11, l21, l22
        C[:, axis, j], C[:, axis, j + 1] = 0.5 * sigma[:, axis], 0.5 * _SQRT3 * sigma[:, axis]
    return Phi, Gam, C


def dryden_params(sigma, length, speed, mean, direction_deg, dt: float) -> DrydenParams:
    """Batched :class:`DrydenParams` (NumPy, leading axis ``n``) of :func:`filter_matrices` and the mean wind.

    ``speed`` is the advection speed of the filters (the floored mean wind), ``mean`` the mean wind added to
    the output, ``direction_deg`` the heading the mean wind blows toward (deg, from ``+x`` toward ``+y``).
    """
    Phi, Gam, C = filter_matrices(sigma, length, speed, dt)
    chi = np.deg2rad(np.atleast_1d(np.asarray(direction_deg, float)))
    return DrydenParams(
        Phi=Phi,
        Gamma=Gam,
        C=C,
        heading=np.stack([np.cos(chi), np.sin(chi)], axis=-1),
        mean=np.atleast_1d(np.asarray(mean, float)),
    )


def autocorrelation(sigma, length, speed, tau) -> np.ndarray:
    """Dryden autocorrelations ``(..., 3)`` at lags ``tau`` (s): u ``sigma^2 e^{-a}``, v, w
    ``sigma^2 (1 - a/2) e^{-a}``, ``a = V |tau| / L``."""
    sigma, length = np.asarray(sigma, float), np.asarray(length, float)
    a = np.asarray(speed, float) * np.abs(np.asarray(tau, float))[..., None] / length
    shape = np.stack([np.ones_like(a[..., 0]), 1.0 - 0.5 * a[..., 1], 1.0 - 0.5 * a[..., 2]], axis=-1)
    return sigma**2 * shape * np.exp(-a)


# ---- JAX: one realization (params of ONE realization, no leading axis)


def init(params: DrydenParams, n0):
    """Stationary initial state ``x_0 = n_0`` (the filters' coordinates have identity covariance): ``(5,)``."""
    return jnp.asarray(n0, jnp.asarray(params.Phi).dtype)


def output(params: DrydenParams, x):
    """World-frame wind velocity ``(3,)`` (m/s, z down) of state ``x``: turbulence rotated by ``chi`` plus ``U``."""
    g = params.C @ x  # along, cross, vertical
    c, s = params.heading[0], params.heading[1]
    along = params.mean + g[0]
    return jnp.stack([c * along - s * g[1], s * along + c * g[1], g[2]])


def update(params: DrydenParams, x, n_k):
    """``x_k = Phi x_{k-1} + Gamma n_k``; returns ``(x_k, wind_k)`` (world frame, m/s)."""
    dtype = jnp.asarray(params.Phi).dtype
    x_new = params.Phi @ x + params.Gamma @ jnp.asarray(n_k, dtype)
    return x_new, output(params, x_new)


def sequence(params: DrydenParams, normals):
    """Wind ``(K, 3)`` of one realization from its normals ``(K, 5)`` (``x_0 = n_0``), by ``lax.scan``."""
    x0 = init(params, normals[0])

    def body(x, n):
        x, w = update(params, x, n)
        return x, w

    _, ws = jax.lax.scan(body, x0, normals[1:])
    return jnp.concatenate([output(params, x0)[None, :], ws])


def reference_sequence(params: DrydenParams, normals: np.ndarray) -> np.ndarray:
    """NumPy loop of :func:`sequence` for one realization (the reference of the tests)."""
    Phi, Gam, C = (np.asarray(a, float) for a in (params.Phi, params.Gamma, params.C))
    c, s = (float(v) for v in np.asarray(params.heading))
    U = float(np.asarray(params.mean))
    normals = np.asarray(normals, float)
    out = np.zeros((normals.shape[0], 3))
    x = normals[0].copy()
    for k in range(normals.shape[0]):
        if k:
            x = Phi @ x + Gam @ normals[k]
        g = C @ x
        out[k] = [c * (U + g[0]) - s * g[1], s * (U + g[0]) + c * g[1], g[2]]
    return out
