"""Generalized Observer Scheme bank (paper Section 3.2, Eq. 34-35, Table 2).

Member ``k`` is driven by every sensor but sensor ``k``.  Without that sensor
part of the state may be unobservable (positions and yaw are integrators:
without the x sensor the whole x channel is invisible, paper-notes §16), and no
strict LMI holds on the full state.  Its residual does not involve that part,
so each member is designed on its *observable quotient*: the largest subspace
``V`` that is invariant under every ``A_i`` and invisible to ``C^k`` is
factored out, ``zeta = Q^T xi`` with ``Q`` an orthonormal basis of ``V^perp``.
Because ``A_i V ⊂ V`` and ``C^k V = 0``::

    zeta' = (Q^T A_i Q) zeta + Q^T B_i u + Q^T R_i d,   y^k = (C^k Q) zeta + D_d^k d

exactly, and the LMIs of :mod:`lpvjax.design.observer` are solved on that model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..choices import Solver
from ..errors import SynthesisError
from .observer import ObserverGains, is_observable, synthesize_observer, weighting


def unobservable_subspace(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (n, k) of the largest ``{A_i}``-invariant subspace in ``ker C``.

    Iterates ``V_{j+1} = {v in V_j : A_i v in V_j for all i}`` from
    ``V_0 = ker C`` until the dimension stops falling.
    """
    n = A.shape[1]
    M = np.atleast_2d(C)
    V = scipy.linalg.null_space(M, rcond=tol)
    while V.shape[1] > 0:
        Vperp = scipy.linalg.null_space(V.T, rcond=tol) if V.shape[1] < n else np.zeros((n, 0))
        rows = [C] + [Vperp.T @ Ai for Ai in A]
        Vn = scipy.linalg.null_space(np.vstack(rows), rcond=tol)
        if Vn.shape[1] == V.shape[1]:
            return Vn
        V = Vn
    return V


@dataclass(frozen=True)
class BankMember:
    """One GOS observer, on its observable quotient."""

    excluded: int  # the sensor it does not use
    sensors: np.ndarray  # indices (into the sensor list) it uses
    Q: np.ndarray  # (n, n_k): zeta = Q^T xi
    C: np.ndarray  # (p-1, n_k) = C^k Q
    Dd: np.ndarray  # (p-1, q)
    gains: ObserverGains

    @property
    def dim(self) -> int:
        return self.Q.shape[1]


def synthesize_bank(
    model,
    disk,
    decay,
    weighting_kind: str,
    solver: str = Solver.CLARABEL,
    sensor_names=None,
    on_member: Callable[[BankMember], None] | None = None,
) -> list[BankMember]:
    """Synthesize one observer per sensor (member k without sensor k); ``on_member`` is called after each."""
    p = model.C.shape[0]
    names = list(sensor_names or range(p))
    if p < 2:
        raise SynthesisError("GOS bank needs at least 2 sensors (each member drops one)")
    members = []
    for k in range(p):
        keep = np.array([j for j in range(p) if j != k])
        Ck, Dk = model.C[keep], model.Dd[keep]
        V = unobservable_subspace(model.A, Ck)
        Q = scipy.linalg.null_space(V.T) if V.shape[1] else np.eye(model.n)
        Ao = np.stack([Q.T @ Ai @ Q for Ai in model.A])
        Bo = np.stack([Q.T @ Bi for Bi in model.B])
        Ro = np.stack([Q.T @ Ri for Ri in model.R])
        Co = Ck @ Q
        for i, Ai in enumerate(Ao):
            if not is_observable(Ai, Co):
                raise SynthesisError(
                    f"GOS member without sensor {names[k]!r}: its observable quotient is not observable at "
                    f"vertex {i} (the unobservable subspace changes between vertices); use --coordinates heading "
                    "or add sensors"
                )
        W = weighting(Dk, weighting_kind)
        g = synthesize_observer(
            Ao,
            Bo,
            Ro,
            Co,
            Dk,
            W,
            disk=disk,
            decay=decay,
            name=f"bank member without sensor {names[k]!r}",
            solver=solver,
        )
        members.append(BankMember(excluded=k, sensors=keep, Q=Q, C=Co, Dd=Dk, gains=g))
        if on_member is not None:
            on_member(members[-1])
    return members


def fault_transfer(member: BankMember, sensor: int, vertex: int, omega: np.ndarray) -> np.ndarray:
    """Frequency response (len(omega), p-1) from a fault on ``sensor`` to member's residual vector.

    From Eq. 6-7 with ``y`` carrying the fault ``e_k f``:
    ``r = W [(I - C T2) e_k - C (s I - N)^-1 L e_k] f``.
    """
    g = member.gains
    pos = int(np.where(member.sensors == sensor)[0][0])
    e = np.zeros(len(member.sensors))
    e[pos] = 1.0
    N, L, C, W, T2 = g.N[vertex], g.L[vertex], member.C, g.W, g.T2
    n = N.shape[0]
    out = []
    for w in omega:
        X = np.linalg.solve(1j * w * np.eye(n) - N, L @ e)
        out.append(W @ ((np.eye(len(e)) - C @ T2) @ e - C @ X))
    return np.array(out)


def incidence_matrix(members: list[BankMember], tol: float = 1e-6) -> np.ndarray:
    """Table 2 from the structure: ``[r, k] = 1`` if residual r responds to a fault on sensor k.

    Response is the peak gain of :func:`fault_transfer` over a frequency grid
    and every vertex; a residual never responds to the sensor it does not use.
    """
    p = len(members)
    omega = np.concatenate([[0.0], np.logspace(-3, 3, 61)])
    inc = np.zeros((p, p))
    for r, mem in enumerate(members):
        for k in mem.sensors:
            peak = max(
                np.abs(fault_transfer(mem, int(k), i, omega)).max() for i in range(mem.gains.N.shape[0])
            )
            inc[r, k] = 1.0 if peak > tol else 0.0
    return inc


def isolability(inc: np.ndarray) -> dict:
    """Which sensor faults are undetectable, or detectable but not isolable.

    A fault on sensor k is detectable when its column has a 1, isolable when
    its column also differs from every other column (and from the fault-free
    all-zero signature).
    """
    p = inc.shape[1]
    undetectable = [k for k in range(p) if not inc[:, k].any()]
    not_isolable = [
        k
        for k in range(p)
        if k not in undetectable and any(np.array_equal(inc[:, k], inc[:, j]) for j in range(p) if j != k)
    ]
    return {"undetectable": undetectable, "not_isolable": not_isolable}
