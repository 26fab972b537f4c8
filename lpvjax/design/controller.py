"""Comparator-integrator tracking controller (paper Eq. 8-9, 36-46, Theorem 2, Corollary 2).

Augmented system (Eq. 36), ``x_c = [x; eps]``, ``eps' = w - C_t x - D_t d`` (Eq. 8)::

    A_ci = [[A_i, 0], [-C_t, 0]],  B_ci = [[B_i], [0]],  R_i^bar = [[R_i], [-D_t]],  B_w = [[0], [I]]

Control law (Eq. 9): ``u = K_j x_c`` blended as ``sum_j rho_j K_j``, so the
closed loop is ``sum_i sum_j rho_i rho_j (A_ci + B_ci K_j)`` (Eq. 37, with the
sign of paper-notes §8).  With ``X = P^-1`` and ``Xi_j = K_j X`` every condition is
an LMI ``Upsilon_ij < 0`` affine in the pair (i, j):

* alpha-stability (Corollary 2): ``He(A_ci X + B_ci Xi_j) + 2 alpha X < 0``;
* speed bound (an LMI disk of radius ``r_c`` about the origin, Chilali-Gahinet):
  ``[[-r_c X, A_ci X + B_ci Xi_j], [*, -r_c X]] < 0`` -- without it the
  gamma-minimization drives the gains to 1e7 (measured), closed-loop poles
  to -1e5 and the discrete-time simulation to instability;
* bounded-real lemma (Theorem 2, paper-notes §8) from ``[d; w]`` to ``x_c``::

      [[He(A_ci X + B_ci Xi_j), B_Rw_i, X], [*, -gamma_c^2 I, 0], [*, *, -I]] < 0

The double sum is relaxed by Tuan's conditions (Eq. 45-46) over *ordered*
pairs (paper-notes §18): ``Upsilon_ii < 0`` and
``2/(h-1) Upsilon_ii + Upsilon_ij + Upsilon_ji < 0`` for all i != j.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..choices import Solver
from .lmi import SolveInfo, neg_def, solve, solved, unique_vertices


def augmented(A: np.ndarray, B: np.ndarray, R: np.ndarray, Ct: np.ndarray, Dt: np.ndarray):
    """Vertex matrices of Eq. 36: ``(Abar (h,n+t,n+t), Bbar (h,n+t,m), BRw (h,n+t,q+t))``."""
    h, n, m = B.shape
    t = Ct.shape[0]
    q = R.shape[2]
    Ab = np.zeros((h, n + t, n + t))
    Ab[:, :n, :n] = A
    Ab[:, n:, :n] = -Ct
    Bb = np.zeros((h, n + t, m))
    Bb[:, :n] = B
    BRw = np.zeros((h, n + t, q + t))
    BRw[:, :n, :q] = R
    BRw[:, n:, :q] = -Dt
    BRw[:, n:, q:] = np.eye(t)
    return Ab, Bb, BRw


def relaxed(upsilon: Callable[[int, int], cp.Expression], h: int) -> list[cp.Constraint]:
    """Tuan's relaxation (Eq. 45-46) over ordered pairs (paper-notes §18)."""
    cons = [neg_def(upsilon(i, i)) for i in range(h)]
    for i in range(h):
        for j in range(h):
            if i != j:
                cons.append(neg_def((2.0 / (h - 1)) * upsilon(i, i) + upsilon(i, j) + upsilon(j, i)))
    return cons


@dataclass(frozen=True)
class ControllerGains:
    K: np.ndarray  # (h, m, n+t)
    Acl: np.ndarray  # (h, h, n+t, n+t): A_ci + B_ci K_j
    X: np.ndarray  # (n+t, n+t)
    gamma_c: float
    alpha: float
    radius: float
    info: SolveInfo

    @property
    def max_gain(self) -> float:
        return float(np.abs(self.K).max())


def synthesize_controller(
    A, B, R, Ct, Dt, alpha: float = 1.5, radius: float = 10.0, solver: str = Solver.CLARABEL
) -> ControllerGains:
    """Minimize gamma_c subject to Corollary 2 + speed bound + Theorem 2, relaxed by Eq. 45-46.

    Raises
    ------
    SynthesisError
        Infeasible or unsolved (names the LMI and a remedy).
    """
    Ab_all, Bb_all, BRw_all = augmented(A, B, R, Ct, Dt)
    first, group = unique_vertices(Ab_all, Bb_all, BRw_all)
    Ab, Bb, BRw = Ab_all[first], Bb_all[first], BRw_all[first]
    h, nc, m = Bb.shape
    w = BRw.shape[2]
    X = cp.Variable((nc, nc), symmetric=True)
    Xi = [cp.Variable((m, nc)) for _ in range(h)]
    eta = cp.Variable(nonneg=True)  # gamma_c^2
    Z = {}

    def z(i, j):
        if (i, j) not in Z:
            Z[i, j] = Ab[i] @ X + Bb[i] @ Xi[j]
        return Z[i, j]

    def ups_alpha(i, j):
        return z(i, j) + z(i, j).T + 2 * alpha * X

    def ups_disk(i, j):
        return cp.bmat([[-radius * X, z(i, j)], [z(i, j).T, -radius * X]])

    def ups_brl(i, j):
        return cp.bmat(
            [
                [z(i, j) + z(i, j).T, BRw[i], X],
                [BRw[i].T, -eta * np.eye(w), np.zeros((w, nc))],
                [X, np.zeros((nc, w)), -np.eye(nc)],
            ]
        )

    cons: list[cp.Constraint] = [X >> 1e-6 * np.eye(nc)]
    for ups in (ups_alpha, ups_disk, ups_brl):
        cons += relaxed(ups, h)
    prob = cp.Problem(cp.Minimize(eta), cons)
    info = solve(
        prob,
        f"controller (Corollary 2 alpha={alpha} + speed disk r={radius} + Theorem 2, "
        f"relaxation Eq. 45-46, {h} distinct of {len(group)} vertices)",
        "lower alpha, raise --ctrl-radius, narrow the vertex range or use --coordinates heading",
        first=solver,
    )
    X_val, eta_val = solved(X, info, "X"), float(solved(eta, info, "eta"))
    Xi_val = [solved(v, info, f"Xi_{j}") for j, v in enumerate(Xi)]
    Xv = 0.5 * (X_val + X_val.T)
    K = np.stack([np.linalg.solve(Xv, Xi_val[group[j]].T).T for j in range(len(group))])  # K_j = Xi_j X^-1
    Acl = np.stack(
        [np.stack([Ab_all[i] + Bb_all[i] @ K[j] for j in range(len(group))]) for i in range(len(group))]
    )
    return ControllerGains(
        K=K,
        Acl=Acl,
        X=Xv,
        gamma_c=float(np.sqrt(max(eta_val, 0.0))),
        alpha=float(alpha),
        radius=float(radius),
        info=info,
    )
