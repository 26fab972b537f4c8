"""Solving the LMI problems: solver choice, fallback and status checks.

SDPs of this size are fragile (paper-notes §17): Clarabel sometimes stops with a
solver error or an inaccurate status, SCS's default tolerance is loose.  We
accept only the status ``optimal``, try Clarabel first and fall back to SCS
(with tight tolerances) with a warning, and every answer is checked by the
independent certificates afterwards (:mod:`lpvjax.design.certificates`).
Strict inequalities are imposed with a margin, ``M <= -eps I``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..choices import Solver, values
from ..errors import SynthesisError

#: Margin that stands in for a strict inequality ``M < 0``.
EPS = 1e-7
SOLVERS = values(Solver)


@dataclass(frozen=True)
class SolveInfo:
    """What a solve did: which solver succeeded, its status and timings."""

    name: str
    solver: str
    status: str
    seconds: float
    attempts: tuple[str, ...]

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "solver": self.solver,
            "status": self.status,
            "seconds": round(self.seconds, 4),
            "attempts": list(self.attempts),
        }


def sym(M: cp.Expression) -> cp.Expression:
    """Symmetric part (cvxpy needs exact symmetry for ``<<``)."""
    return 0.5 * (M + M.T)


def neg_def(M: cp.Expression, eps: float = EPS) -> cp.Constraint:
    """Constraint ``M <= -eps I`` (``M`` square cvxpy expression)."""
    return sym(M) << -eps * np.eye(M.shape[0])


def solve(problem: cp.Problem, name: str, remedy: str, first: str = Solver.CLARABEL) -> SolveInfo:
    """Solve ``problem`` with ``first`` then the other solver; raise on failure.

    Parameters
    ----------
    problem : cvxpy.Problem
    name : str
        Name of the LMI for messages (e.g. ``"observer (Theorem 1 + Corollary 1)"``).
    remedy : str
        What the user can change when the LMI is infeasible.
    first : {"clarabel", "scs"}
        Solver tried first.

    Raises
    ------
    SynthesisError
        Neither solver returned ``optimal``; the message names the LMI,
        each solver's status and the remedy.
    """
    if first not in SOLVERS:
        raise SynthesisError(f"unknown solver {first!r}; choose from {SOLVERS}")
    order = [first] + [s for s in SOLVERS if s != first]
    attempts: list[str] = []
    t0 = time.perf_counter()
    for k, solver in enumerate(order):
        try:
            if solver == Solver.CLARABEL:
                problem.solve(solver=cp.CLARABEL)
            else:
                problem.solve(solver=cp.SCS, eps=1e-8, max_iters=20_000)
            status = problem.status
        except cp.SolverError:
            status = "solver error"
        attempts.append(f"{solver}: {status}")
        if status == cp.OPTIMAL:
            if k > 0:
                warnings.warn(
                    f"LMI {name}: {order[0]} failed ({attempts[0]}); used {solver}",
                    RuntimeWarning,
                    stacklevel=2,
                )
            return SolveInfo(name, solver, status, time.perf_counter() - t0, tuple(attempts))
    infeasible = any("infeasible" in a for a in attempts)
    kind = "infeasible" if infeasible else "not solved"
    raise SynthesisError(f"LMI {name} is {kind} ({'; '.join(attempts)}); {remedy}")


def solved(var: cp.Variable, info: SolveInfo, label: str) -> np.ndarray:
    """The value ``var`` holds after the solve ``info`` reports.

    Raises
    ------
    SynthesisError
        The solver reported ``optimal`` but left ``var`` without a value.
    """
    value = var.value
    if value is None:
        raise SynthesisError(
            f"LMI {info.name}: {info.solver} reported {info.status} but left no value for {label}; "
            "rerun with the other solver (--solver)"
        )
    return value


def unique_vertices(*mats: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Group vertices whose matrices coincide (to ``tol``, relative).

    Identical vertices add only redundant constraints (and degenerate,
    non-unique optima that the interior-point solvers report as inaccurate);
    the LMIs are solved on the distinct ones and the gains broadcast back.

    Returns
    -------
    first : ndarray of int
        Index of the first vertex of each group.
    group : ndarray of int, shape (h,)
        Group of every vertex.
    """
    h = mats[0].shape[0]
    first: list[int] = []
    group = np.zeros(h, dtype=int)
    for i in range(h):
        for g, j in enumerate(first):
            if all(np.abs(M[i] - M[j]).max() <= tol * max(1.0, np.abs(M[j]).max()) for M in mats):
                group[i] = g
                break
        else:
            group[i] = len(first)
            first.append(i)
    return np.array(first), group
