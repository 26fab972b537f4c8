"""A yaw-channel observer for the exact input rotation (paper-notes §24).

The yaw channel of Eq. 3 is exactly decoupled at hover: ``psi' = r``, ``r' = u4 / I_z`` (with
``I_x = I_y = I_z`` the gyroscopic term vanishes, paper-notes §2).  The input rotation of the heading
coordinates (paper-notes §15) needs a yaw that is neither the raw measurement (its sensor disturbance
``D_d d`` is rotated into the roll/pitch torques) nor the main observer's estimate (whose ``T2`` mixes every
sensor, so that every sensor fault reaches it, paper-notes §20).  This observer uses the psi sensor alone and
the known torque ``u4``::

    xi_hat' = A xi_hat + B u4 + L (psi_m - C xi_hat),   xi = [psi, r],   psi_m = psi + D_psi d

Error ``e = xi - xi_hat``: ``e' = (A - L C) e - L D_psi d``.  ``L`` minimizes the H-infinity norm ``gamma``
from ``d`` to the yaw error ``C e`` subject to the poles of ``A - L C`` lying in a disk (the same LMI pair
as Theorem 1 + Corollary 1, on two states).  At DC the estimate follows the measurement, so
``gamma >= |D_psi|``; the H-infinity objective then selects the best-damped gain inside the disk, and the
disk sets the bandwidth (a project choice, measured in ``docs/attribution.md``).
"""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np

from ..choices import Solver
from .lmi import SolveInfo, neg_def, solve, solved
from .model import QuadrotorParams

__all__ = ["YawObserver", "yaw_channel", "synthesize_yaw_observer", "DEFAULT_YAW_DISK"]

#: Pole disk of the yaw observer (centre, radius): poles with real parts in [-3.5, -0.5] rad/s.
DEFAULT_YAW_DISK = (-2.0, 1.5)


@dataclasses.dataclass(frozen=True)
class YawObserver:
    """Gains and certificates' inputs of the yaw observer."""

    A: np.ndarray  # (2, 2)
    B: np.ndarray  # (2, 1) input u4
    C: np.ndarray  # (1, 2)
    D: np.ndarray  # (1, 1) sensor disturbance D_psi
    L: np.ndarray  # (2, 1)
    P: np.ndarray  # (2, 2) Lyapunov matrix
    gamma: float
    info: SolveInfo

    @property
    def error_system(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A - L C, -L D, C, 0)``: from ``d`` to the yaw error."""
        return self.A - self.L @ self.C, -self.L @ self.D, self.C, np.zeros((1, 1))


def yaw_channel(params: QuadrotorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the yaw channel ``[psi, r]`` with input ``u4`` and output ``psi``."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0 / params.Iz]])
    C = np.array([[1.0, 0.0]])
    return A, B, C


def synthesize_yaw_observer(
    params: QuadrotorParams,
    d_psi: float,
    disk: tuple[float, float] = DEFAULT_YAW_DISK,
    solver: str = Solver.CLARABEL,
) -> YawObserver:
    """Minimize ``gamma`` (H-infinity, ``d`` -> yaw error) with the poles of ``A - L C`` in ``disk``.

    Raises
    ------
    SynthesisError
        The LMIs are infeasible or unsolved.
    """
    A, B, C = yaw_channel(params)
    D = np.array([[float(d_psi)]])
    centre, radius = float(disk[0]), float(disk[1])
    P = cp.Variable((2, 2), symmetric=True)
    Y = cp.Variable((2, 1))  # Y = P L
    eta = cp.Variable(nonneg=True)  # gamma^2
    PN = P @ A - Y @ C
    cons = [
        P >> 1e-3 * np.eye(2),
        # bounded-real lemma for e' = (A - L C) e - L D d, z = C e
        neg_def(
            cp.bmat(
                [
                    [PN + PN.T, -Y @ D, C.T],
                    [(-Y @ D).T, -eta * np.eye(1), np.zeros((1, 1))],
                    [C, np.zeros((1, 1)), -np.eye(1)],
                ]
            )
        ),
        # pole disk |lambda - centre| < radius
        neg_def(cp.bmat([[-radius * P, PN - centre * P], [(PN - centre * P).T, -radius * P]])),
    ]
    prob = cp.Problem(cp.Minimize(eta + 1e-6 * cp.trace(P)), cons)
    info = solve(
        prob,
        "yaw observer (bounded-real lemma + disk, 2 states)",
        "widen DesignConfig.yaw_disk",
        first=solver,
    )
    P_val, Y_val, eta_val = solved(P, info, "P"), solved(Y, info, "Y"), float(solved(eta, info, "eta"))
    Pv = 0.5 * (P_val + P_val.T)
    L = np.linalg.solve(Pv, Y_val)
    return YawObserver(A=A, B=B, C=C, D=D, L=L, P=Pv, gamma=float(np.sqrt(max(eta_val, 0.0))), info=info)
