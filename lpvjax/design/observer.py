"""Robust H-infinity LPV observer (paper Eq. 6-7, 18-21, Theorem 1, Corollary 1).

Observer (Eq. 6-7)::

    z' = sum_i rho_i (N_i z + G_i u + L_i y),   x_hat = z + T2 y,   r = W (y - C x_hat)

with ``[T1 T2] = [I 0] [[I, 0], [C, D_d]]^+`` (Eq. 20), so that
``T1 + T2 C = I`` (Eq. 12) and ``T2 D_d = 0`` (Eq. 13);
``N_i = T1 A_i - K_i C`` (Eq. 18), ``G_i = T1 B_i`` (Eq. 17) and
``L_i = K_i + N_i T2`` (Eq. 19, corrected per paper-notes §5).  The error system
(equation after Eq. 20) is ``e' = N_i e + (T1 R_i - K_i D_d) d``,
``r = W C e + W D_d d``.

LMIs, with ``Phi_i = P K_i`` (paper-notes §6), common ``P > 0``, for every vertex i:

* H-infinity (Eq. 21)::

      [ He(P T1 A_i - Phi_i C) + 2 beta P   P T1 R_i - Phi_i D_d   (W C)^T   ]
      [ *                                  -gamma^2 I             (W D_d)^T ] < 0
      [ *                                   *                     -I        ]

* disk D(centre, radius) pole placement (Corollary 1, Chilali-Gahinet [7])::

      [ -radius P                        -centre P + P T1 A_i - Phi_i C ]
      [ *                                -radius P                      ] < 0

  (the paper's centre "-varrho" is our ``centre``).  Eq. 32 as printed
  merges the two blocks in a way that is not an H-infinity condition for the
  continuous-time error system; we impose both LMIs with the same ``P``.
* ``beta`` is a decay margin (``Re lambda < -beta``): minimizing gamma pushes
  eigenvalues to the region's boundary (Remark 1), the margin keeps them off
  the imaginary axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..choices import Solver, Weighting
from ..errors import ConfigError, SynthesisError
from .lmi import SolveInfo, neg_def, solve, solved, unique_vertices

#: weight of the trace(P)/n regularization (see synthesize_observer)
P_REG = 1e-6
P_MIN = 1e-3


def t_matrices(C: np.ndarray, Dd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``T1, T2`` of Eq. 20: ``[T1 T2] = [I_n 0] [[I, 0], [C, D_d]]^+``."""
    p, n = C.shape
    q = Dd.shape[1]
    M = np.block([[np.eye(n), np.zeros((n, q))], [C, Dd]])
    T = np.hstack([np.eye(n), np.zeros((n, q))]) @ np.linalg.pinv(M)
    return T[:, :n], T[:, n:]


def weighting(Dd: np.ndarray, kind: str = "projector") -> np.ndarray:
    """Residual weighting ``W`` (see ``docs/design.md``).

    ``"projector"`` (default): the orthogonal projector onto the complement of
    ``range(D_d)``, ``W = I - D_d D_d^+``.  It removes the direct feedthrough
    ``W D_d`` of the disturbance into the residual, whose norm is otherwise a
    floor that fixes the optimal gamma whatever the observer does
    (paper-notes §11, §17).  ``"identity"``: ``W = I`` (gamma = ||D_d|| then).
    """
    p = Dd.shape[0]
    if kind == Weighting.IDENTITY:
        return np.eye(p)
    if kind == Weighting.PROJECTOR:
        return np.eye(p) - Dd @ np.linalg.pinv(Dd)
    raise ConfigError(f"weighting must be 'projector' or 'identity', got {kind!r}")


def is_observable(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> bool:
    """Kalman rank test of ``(A, C)`` (one vertex)."""
    n = A.shape[0]
    O = [C]
    for _ in range(n - 1):
        O.append(O[-1] @ A)
    s = np.linalg.svd(np.vstack(O), compute_uv=False)
    return bool(s[-1] > tol * max(1.0, s[0])) if s.size >= n else False


@dataclass(frozen=True)
class ObserverGains:
    """Synthesized observer (all arrays NumPy; ``h`` vertices)."""

    N: np.ndarray  # (h, n, n)
    G: np.ndarray  # (h, n, m)
    L: np.ndarray  # (h, n, p)
    K: np.ndarray  # (h, n, p)
    T1: np.ndarray  # (n, n)
    T2: np.ndarray  # (n, p)
    W: np.ndarray  # (p, p)
    Bd: np.ndarray  # (h, n, q)   T1 R_i - K_i D_d
    Cr: np.ndarray  # (p, n)      W C
    Dr: np.ndarray  # (p, q)      W D_d
    P: np.ndarray  # (n, n)
    gamma: float
    info: SolveInfo


def synthesize_observer(
    A: np.ndarray,
    B: np.ndarray,
    R: np.ndarray,
    C: np.ndarray,
    Dd: np.ndarray,
    W: np.ndarray,
    disk: tuple[float, float] = (-0.5, 0.5),
    decay: float = 0.2,
    name: str = "observer",
    solver: str = Solver.CLARABEL,
) -> ObserverGains:
    """Minimize gamma subject to Theorem 1 + Corollary 1 at every vertex.

    Parameters
    ----------
    A, B, R : ndarray, shapes (h, n, n), (h, n, m), (h, n, q)
    C, Dd, W : ndarray, shapes (p, n), (p, q), (p, p)
    disk : (centre, radius)
        Pole region ``|lambda - centre| < radius`` (paper: centre -0.5, radius 0.5).
    decay : float
        Decay margin ``beta >= 0``: ``Re lambda(N_i) < -beta`` (Remark 1 guard).

    Raises
    ------
    SynthesisError
        The LMIs are infeasible or unsolved (names the LMI and a remedy).
    """
    h_all, n, _ = A.shape
    first, group = unique_vertices(A, B, R)
    A, B_all, R_all = A[first], B, R
    R = R_all[first]
    h = len(first)
    p = C.shape[0]
    q = Dd.shape[1]
    centre, radius = float(disk[0]), float(disk[1])
    T1, T2 = t_matrices(C, Dd)
    P = cp.Variable((n, n), symmetric=True)
    Phi = [cp.Variable((n, p)) for _ in range(h)]
    eta = cp.Variable(nonneg=True)  # gamma^2
    WC, WD = W @ C, W @ Dd
    cons: list[cp.Constraint] = [P >> np.eye(n) * P_MIN]
    for i in range(h):
        PN = P @ (T1 @ A[i]) - Phi[i] @ C
        Bd = P @ (T1 @ R[i]) - Phi[i] @ Dd
        # Eq. 21 (+ decay margin)
        cons.append(
            neg_def(
                cp.bmat(
                    [
                        [PN + PN.T + 2 * decay * P, Bd, WC.T],
                        [Bd.T, -eta * np.eye(q), WD.T],
                        [WC, WD, -np.eye(p)],
                    ]
                )
            )
        )
        # Corollary 1: disk LMI region
        M = -centre * P + PN
        cons.append(neg_def(cp.bmat([[-radius * P, M], [M.T, -radius * P]])))
    # min gamma^2 has no well-conditioned minimizer here: it is approached with P -> 0 and
    # ever larger K (solvers then report 'optimal_inaccurate'). P >= 1e-3 I and a tiny trace
    # term select a well-conditioned solution within ~1e-6 of the infimum over that set.
    prob = cp.Problem(cp.Minimize(eta + P_REG * cp.trace(P) / n), cons)
    info = solve(
        prob,
        f"{name} (Theorem 1 Eq. 21 + Corollary 1 disk, {h} distinct of {h_all} vertices)",
        "widen the disk, lower the decay margin, narrow the vertex range or use --coordinates heading",
        first=solver,
    )
    P_val, eta_val = solved(P, info, "P"), float(solved(eta, info, "eta"))
    Phi_val = [solved(v, info, f"Phi_{i}") for i, v in enumerate(Phi)]
    Pv = 0.5 * (P_val + P_val.T)
    K = np.stack([np.linalg.solve(Pv, Phi_val[group[i]]) for i in range(h_all)])  # K_i = P^-1 Phi_i
    A = A[group]
    N = np.stack([T1 @ A[i] - K[i] @ C for i in range(h_all)])  # Eq. 18
    G = np.stack([T1 @ B_all[i] for i in range(h_all)])  # Eq. 17
    L = np.stack([K[i] + N[i] @ T2 for i in range(h_all)])  # Eq. 19 (paper-notes §5)
    Bd = np.stack([T1 @ R_all[i] - K[i] @ Dd for i in range(h_all)])
    gamma = float(np.sqrt(max(eta_val, 0.0)))
    if not np.all(np.isfinite(K)):
        raise SynthesisError(f"LMI {name}: the solver returned non-finite gains K_i = P^-1 Phi_i")
    return ObserverGains(
        N=N, G=G, L=L, K=K, T1=T1, T2=T2, W=W, Bd=Bd, Cr=WC, Dr=WD, P=Pv, gamma=gamma, info=info
    )
