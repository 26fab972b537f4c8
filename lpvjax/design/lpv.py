"""LPV vertex models of the quadrotor (paper Eq. 4-5, 47) and design coordinates.

Two coordinate systems are supported (see ``docs/design.md``):

``"paper"``
    The states and inputs of Eq. 1-2.  Linearized at hover, the yaw enters
    ``A_i`` through the tilt-to-acceleration coupling (paper-notes §13), which
    rotates by 206 deg across the paper's vertices; no common Lyapunov matrix
    exists for them (paper-notes §14).
``"heading"`` (default)
    The exact yaw rotation of paper-notes §15: tilt and tilt-rate states and the
    roll/pitch torque inputs are expressed in the yaw-aligned frame::

        [tau_x, tau_y] = -S(psi) [theta, phi]      S(psi) = [[c, s], [s, -c]]
        [nu_x,  nu_y ] = -S(psi) [q, p]
        [v_x,   v_y  ] = -S(psi) diag(d/Iy, d/Ix) [u3, u2] * Ibar/d

    ``S`` is orthogonal and its own inverse, so the map is exact and
    invertible; it is applied on-line with the measured yaw.  Design state
    ordering ``[x, y, z, psi, tau_x, tau_y, u, v, w, nu_x, nu_y, r]``, design
    inputs ``[u1, v_x, v_y, u4]``.

Vertex matrices are Jacobians (``jax.jacfwd``) of the nonlinear model,
written in the chosen coordinates, at hover with yaw ``psi_i``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..choices import Coordinates, values
from ..errors import ConfigError
from .model import N_INPUTS, N_STATES, STATE_NAMES, QuadrotorParams, dynamics

COORDINATES = values(Coordinates)
DESIGN_STATE_NAMES = {
    Coordinates.PAPER: STATE_NAMES,
    Coordinates.HEADING: ("x", "y", "z", "psi", "tau_x", "tau_y", "u", "v", "w", "nu_x", "nu_y", "r"),
}
#: Sensors whose value differs between the two frames (not measurable as one
#: design state in heading coordinates).
ROTATED_STATES = ("theta", "phi", "p", "q")
DEFAULT_VERTICES = (-1.8, 1.8, 0.0)
DEFAULT_SIGMA = 0.8
DEFAULT_SENSORS = ("x", "y", "z", "psi")
DEFAULT_TRACKED = ("x", "y", "z", "psi")
#: Section 4: D_d = [0.2, 0.4, 0.5, 0.3]^T for the sensors x, y, z, psi.
DEFAULT_DD = {"x": 0.2, "y": 0.4, "z": 0.5, "psi": 0.3}


def scheduling(psi, vertices, sigma: float = DEFAULT_SIGMA):
    """Gaussian scheduling functions of Eq. 47 (sign fixed per paper-notes §3).

    ``mu_i = exp(-1/2 ((psi - psi_i)/sigma)^2)``, ``rho_i = mu_i / sum_j mu_j``.

    Parameters
    ----------
    psi : array_like, scalar or shape (...,)
        Yaw in rad (the measured yaw on-line, paper-notes §4).
    vertices : array_like, shape (h,)
        Vertex yaw values ``psi_i``.
    sigma : float
        Width (0.8 in the paper).

    Returns
    -------
    jax.Array, shape (..., h)
        Convex weights (non-negative, summing to 1).
    """
    psi = jnp.asarray(psi)[..., None]
    z = (psi - jnp.asarray(vertices)) / sigma
    # subtract the max exponent before exp: robust far from every vertex
    a = -0.5 * z * z
    w = jnp.exp(a - jnp.max(a, axis=-1, keepdims=True))
    return w / jnp.sum(w, axis=-1, keepdims=True)


def _S(psi):
    c, s = jnp.cos(psi), jnp.sin(psi)
    return jnp.array([[c, s], [s, -c]])


def to_design_state(x, coordinates: str = Coordinates.HEADING):
    """Map a physical state (Eq. 1) to design coordinates (exact, invertible)."""
    x = jnp.asarray(x)
    if coordinates == Coordinates.PAPER:
        return x
    S = _S(x[3])
    tau = -S @ jnp.stack([x[4], x[5]])
    nu = -S @ jnp.stack([x[10], x[9]])
    return jnp.concatenate([x[:4], tau, x[6:9], nu, x[11:]])


def from_design_state(xi, coordinates: str = Coordinates.HEADING):
    """Inverse of :func:`to_design_state` (``S`` is its own inverse)."""
    xi = jnp.asarray(xi)
    if coordinates == Coordinates.PAPER:
        return xi
    S = _S(xi[3])
    th_ph = -S @ xi[4:6]
    q_p = -S @ xi[9:11]
    return jnp.concatenate([xi[:4], th_ph, xi[6:9], q_p[1:2], q_p[0:1], xi[11:]])


def to_physical_input(
    mu, psi, coordinates: str = Coordinates.HEADING, params: QuadrotorParams = QuadrotorParams()
):
    """Map design inputs to the rotor inputs of Eq. 2, with the (measured) yaw ``psi``."""
    mu = jnp.asarray(mu)
    if coordinates == Coordinates.PAPER:
        return mu
    ibar = 0.5 * (params.Ix + params.Iy)
    # v = -S diag(d/Iy, d/Ix) [u3, u2] Ibar/d  =>  [u3, u2] = diag(Iy/d, Ix/d)(-S) v d/Ibar
    w = -_S(psi) @ mu[1:3] * (params.arm / ibar)
    u3 = w[0] * params.Iy / params.arm
    u2 = w[1] * params.Ix / params.arm
    return jnp.stack([mu[0], u2, u3, mu[3]])


def to_design_input(
    u, psi, coordinates: str = Coordinates.HEADING, params: QuadrotorParams = QuadrotorParams()
):
    """Inverse of :func:`to_physical_input`."""
    u = jnp.asarray(u)
    if coordinates == Coordinates.PAPER:
        return u
    ibar = 0.5 * (params.Ix + params.Iy)
    v = (
        -_S(psi)
        @ jnp.stack([params.arm / params.Iy * u[2], params.arm / params.Ix * u[1]])
        * (ibar / params.arm)
    )
    return jnp.stack([u[0], v[0], v[1], u[3]])


def design_dynamics(
    xi, mu, params: QuadrotorParams = QuadrotorParams(), coordinates: str = Coordinates.HEADING
):
    """Eq. 3 written in design coordinates: ``d xi/dt = J_Phi(x) f(x, u)``."""
    x = from_design_state(xi, coordinates)
    u = to_physical_input(mu, x[3], coordinates, params)
    xdot = dynamics(x, u, params)
    if coordinates == Coordinates.PAPER:
        return xdot
    _, xi_dot = jax.jvp(lambda z: to_design_state(z, coordinates), (x,), (xdot,))
    return xi_dot


def linearize(
    psi_i: float, params: QuadrotorParams = QuadrotorParams(), coordinates: str = Coordinates.HEADING
):
    """Vertex matrices ``(A_i, B_i)`` at hover with yaw ``psi_i`` by ``jax.jacfwd`` (always in float64)."""
    with jax.enable_x64(True):  # local: the design is float64 whatever the process's JAX configuration
        xi0 = jnp.zeros(N_STATES, jnp.float64).at[3].set(psi_i)
        mu0 = jnp.array([params.mass * params.g, 0.0, 0.0, 0.0], jnp.float64)
        # eager on purpose: a jitted Jacobian differs in the last bit (7e-18 in B), and the controller LMI's
        # optimum is flat enough that this moves the gains by 4 % (max |dK| = 29 of 756, gamma_c by 2e-6)
        A = jax.jacfwd(design_dynamics, argnums=0)(xi0, mu0, params, coordinates)
        B = jax.jacfwd(design_dynamics, argnums=1)(xi0, mu0, params, coordinates)
        return np.asarray(A, np.float64), np.asarray(B, np.float64)


@dataclasses.dataclass(frozen=True)
class LPVModel:
    """Polytopic LPV model of Eq. 4 in design coordinates.

    Attributes
    ----------
    A, B, R : ndarray, shapes (h, n, n), (h, n, m), (h, n, q)
        Vertex matrices.
    C : ndarray, shape (p, n)
        Measured outputs (sensors), in design coordinates.
    Dd : ndarray, shape (p, q)
        Disturbance-to-sensor matrix.
    Ct : ndarray, shape (t, n)
        Tracked outputs (kept separate from the sensors).
    """

    coordinates: str
    psi_vertices: np.ndarray
    sigma: float
    A: np.ndarray
    B: np.ndarray
    R: np.ndarray
    C: np.ndarray
    Dd: np.ndarray
    Ct: np.ndarray
    sensors: tuple[str, ...]
    tracked: tuple[str, ...]
    params: QuadrotorParams
    u_eq: np.ndarray

    @property
    def h(self) -> int:
        return self.A.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[1]

    @property
    def sensor_idx(self) -> np.ndarray:
        return np.array([STATE_NAMES.index(s) for s in self.sensors])

    @property
    def tracked_idx(self) -> np.ndarray:
        return np.array([STATE_NAMES.index(s) for s in self.tracked])


def _check_names(names: Sequence[str], field: str) -> tuple[str, ...]:
    names = tuple(names)
    if len(names) == 0:
        raise ConfigError(f"{field} is empty: give at least one of {', '.join(STATE_NAMES)}")
    for s in names:
        if s not in STATE_NAMES:
            raise ConfigError(f"{field}: unknown state {s!r}; choose from {', '.join(STATE_NAMES)}")
    if len(set(names)) != len(names):
        raise ConfigError(f"{field} has duplicates: {list(names)}")
    return names


def _selector(names: Sequence[str]) -> np.ndarray:
    M = np.zeros((len(names), N_STATES))
    for k, s in enumerate(names):
        M[k, STATE_NAMES.index(s)] = 1.0
    return M


def build_lpv(
    psi_vertices: Sequence[float] = DEFAULT_VERTICES,
    sensors: Sequence[str] = DEFAULT_SENSORS,
    tracked: Sequence[str] = DEFAULT_TRACKED,
    coordinates: str = Coordinates.HEADING,
    sigma: float = DEFAULT_SIGMA,
    dd: dict[str, float] | None = None,
    params: QuadrotorParams = QuadrotorParams(),
) -> LPVModel:
    """Build the vertex models of Eq. 4 with Section 4's disturbance matrices.

    ``R_i = e1`` (the disturbance enters the x-velocity of position, Section 4)
    and ``D_d`` from ``dd`` (default Section 4's values for x, y, z, psi; any
    other sensor gets 0).

    Raises
    ------
    ConfigError
        Unknown or duplicate sensor names, empty or duplicate vertices,
        a rotated state measured in heading coordinates, no yaw sensor.
    """
    if coordinates not in COORDINATES:
        raise ConfigError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
    try:
        verts = np.asarray([float(v) for v in psi_vertices], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"psi_vertices must be numbers, got {psi_vertices!r}") from None
    if verts.size == 0:
        raise ConfigError("psi_vertices is empty: give at least one yaw vertex (e.g. -1.8,1.8,0)")
    if len(np.unique(verts)) != verts.size:
        raise ConfigError(f"psi_vertices has duplicates: {verts.tolist()}")
    if not np.all(np.isfinite(verts)):
        raise ConfigError(f"psi_vertices must be finite, got {verts.tolist()}")
    if not (isinstance(sigma, (int, float)) and sigma > 0):
        raise ConfigError(f"sigma (scheduling width) must be > 0, got {sigma!r}")
    sensors = _check_names(sensors, "sensors")
    tracked = _check_names(tracked, "tracked")
    if "psi" not in sensors:
        raise ConfigError(
            "sensors must include 'psi': the observers are scheduled on the measured yaw (paper-notes §4)"
        )
    if coordinates == Coordinates.HEADING:
        bad = [s for s in sensors if s in ROTATED_STATES]
        if bad:
            raise ConfigError(
                f"sensors {bad} are not design states in heading coordinates (they rotate with yaw); "
                "drop them or use --coordinates paper with a narrower vertex range"
            )
    dd = dict(DEFAULT_DD if dd is None else dd)
    for k in dd:
        if k not in STATE_NAMES:
            raise ConfigError(f"dd: unknown sensor {k!r}")
    Dd = np.array([[float(dd.get(s, 0.0))] for s in sensors])
    A = np.zeros((verts.size, N_STATES, N_STATES))
    B = np.zeros((verts.size, N_STATES, N_INPUTS))
    for i, v in enumerate(verts):
        A[i], B[i] = linearize(float(v), params, coordinates)
    R = np.zeros((verts.size, N_STATES, 1))
    R[:, 0, 0] = 1.0
    return LPVModel(
        coordinates=coordinates,
        psi_vertices=verts,
        sigma=float(sigma),
        A=A,
        B=B,
        R=R,
        C=_selector(sensors),
        Dd=Dd,
        Ct=_selector(tracked),
        sensors=sensors,
        tracked=tracked,
        params=params,
        u_eq=np.array([params.mass * params.g, 0.0, 0.0, 0.0]),
    )
