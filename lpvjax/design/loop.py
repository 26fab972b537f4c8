"""The linear loop at frozen scheduling: plant, observers, controller, error systems (NumPy only).

Block formulas shared by the certificates of imported designs (:mod:`lpvjax.design.certificates`) and the
python-control export (:mod:`lpvjax.design.control_export`).  Everything is in design coordinates, as in
``docs/interfaces.md``: at frozen weights ``rho`` (a vertex is ``rho = e_i``) every blended matrix is
``M(rho) = sum_i rho_i M_i``, and the products of the on-line equations (``B(rho) K(rho)``, ``G(rho) K(rho)``)
are exactly the double sums ``sum_ij rho_i rho_j`` of the simulator.

Observer condition (unbiasedness).  An observer ``z' = N z + G mu + L y^k``, ``zeta_hat = z + T2 y^k`` of the
quotient ``zeta = Q^T xi`` (``Q = I`` for the main observer) has the error ``e = M xi - z``,
``M = Q^T - T2 C^k``, with::

    e' = N e + (M A - N M - L C^k) xi + (M B - G) mu + (M R - L D^k) d

so it is an autonomous error system, whatever the plant does, iff ``M A_i - N_i M - L_i C^k = 0`` and
``G_i = M B_i`` at every vertex (Eq. 12-19 of the paper are one way to satisfy them), and its residual
``r = W (y^k - C^k Q zeta_hat)`` reads ``r = W C^k Q e + W (I - C^k Q T2) D^k d`` when also
``C^k (I - Q Q^T) = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .file import Design

__all__ = ["blend", "observer_condition", "error_system", "LoopMatrices", "closed_loop", "tracked_map"]


def blend(M: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """``sum_i rho_i M_i`` of a vertex stack ``M (h, ...)``."""
    return np.tensordot(np.asarray(rho, float), np.asarray(M, float), axes=1)


def observer_condition(A, B, C, N, G, L, T2, Q=None) -> float:
    """Largest relative violation of the observer condition over the vertices (0: an unbiased observer).

    Parameters
    ----------
    A, B : ndarray (h, n, n), (h, n, m)
        Vertex models.
    C : ndarray (p_k, n)
        The sensors the observer reads (``C^k``).
    N, G, L : ndarray (h, n_k, n_k), (h, n_k, m), (h, n_k, p_k)
    T2 : ndarray (n_k, p_k)
    Q : ndarray (n, n_k), optional
        Orthonormal basis of the estimated quotient (default: the identity, a full-order observer).

    Returns
    -------
    float
        ``max_i max(||M A_i - N_i M - L_i C||, ||M B_i - G_i||, ||C (I - Q Q^T)||)`` over the scale
        ``max(1, ||A_i||, ||N_i||, ||L_i C||, ||B_i||)`` (Frobenius norms).
    """
    A, B, N, G, L = (np.asarray(v, float) for v in (A, B, N, G, L))
    C, T2 = np.asarray(C, float), np.asarray(T2, float)
    n = A.shape[1]
    Q = np.eye(n) if Q is None else np.asarray(Q, float)
    M = Q.T - T2 @ C
    worst = float(np.linalg.norm(C @ (np.eye(n) - Q @ Q.T)))
    for Ai, Bi, Ni, Gi, Li in zip(A, B, N, G, L):
        scale = max(1.0, *(float(np.linalg.norm(v)) for v in (Ai, Ni, Li @ C, Bi)))
        dev = max(float(np.linalg.norm(M @ Ai - Ni @ M - Li @ C)), float(np.linalg.norm(M @ Bi - Gi)))
        worst = max(worst, dev / scale)
    return worst


def error_system(R, C, Dd, N, L, T2, W, Q=None):
    """The error system ``e' = N_i e + Bd_i d``, ``r = Cr e + Dr d`` of an unbiased observer.

    Returns
    -------
    Bd, Cr, Dr : ndarray (h, n_k, q), (p_k, n_k), (p_k, q)
        ``Bd_i = M R_i - L_i D^k``, ``Cr = W C^k Q``, ``Dr = W (I - C^k Q T2) D^k`` (``M = Q^T - T2 C^k``);
        for an lpvjax observer (``T2 D^k = 0``) these are the ``*_Bd``, ``*_Cr``, ``*_Dr`` of the design file.
    """
    R, C, Dd, N, L, T2, W = (np.asarray(v, float) for v in (R, C, Dd, N, L, T2, W))
    n = R.shape[1]
    Q = np.eye(n) if Q is None else np.asarray(Q, float)
    M = Q.T - T2 @ C
    Cq = C @ Q
    Bd = np.stack([M @ R[min(i, len(R) - 1)] - L[i] @ Dd for i in range(N.shape[0])])
    return Bd, W @ Cq, W @ (np.eye(C.shape[0]) - Cq @ T2) @ Dd


def tracked_map(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """``(Sy (t, p), Sz (t, n))``: the comparator's tracked outputs ``y_t = Sy y + Sz z`` (Eq. 8).

    A tracked output that is a sensor is measured; any other is the main estimate ``z + T2 y``.
    """
    sidx = [int(i) for i in np.asarray(design.model.sensor_idx)]
    T2 = np.asarray(design.observer.T2, float)
    n, p = T2.shape
    tidx = [int(i) for i in np.asarray(design.model.tracked_idx)]
    Sy, Sz = np.zeros((len(tidx), p)), np.zeros((len(tidx), n))
    for j, i in enumerate(tidx):
        if i in sidx:
            Sy[j, sidx.index(i)] = 1.0
        else:
            Sz[j, i] = 1.0
            Sy[j] = T2[i]
    return Sy, Sz


@dataclass(frozen=True)
class LoopMatrices:
    """State-space matrices of the linear closed loop and the sizes of its blocks.

    States ``[x (n); z (n); z^0 (n_0); ...; z^{p-1}; eps (t)]``, inputs ``[w (t); d (q); f (p)]`` (reference,
    disturbance, additive sensor faults ``y = C x + D_d d + f``), outputs ``[C_t x (t); r^0 (p-1); ...]``
    (true tracked outputs, then every bank member's residual vector).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    n: int
    t: int
    q: int
    p: int
    bank_dims: tuple[int, ...]


def closed_loop(design: Design, rho: np.ndarray, bank: bool = True) -> LoopMatrices:
    """The linear closed loop of ``docs/interfaces.md``'s on-line equations at frozen weights ``rho``.

    Plant ``x' = A x + B mu + R d``, ``y = C x + D_d d + f``; main observer ``z' = N z + G mu + L y``,
    ``x_hat = z + T2 y``; comparator ``eps' = w - y_t``; controller ``mu = K_x x_hat + K_e eps``; bank member
    ``k``: ``z^k' = N^k z^k + G^k mu + L^k y^k``, ``r^k = W^k ((I - C^k T2^k) y^k - C^k z^k)``.  For unbiased
    observers the poles are those of ``controller_Acl`` (Eq. 36 closed loop) and of every ``N`` (separation).

    Parameters
    ----------
    design : Design
    rho : ndarray (h,)
        Frozen scheduling weights (``e_i``: vertex ``i``).
    bank : bool
        Include the bank members (states and residual outputs).
    """
    a, obs = design.model, design.observer
    A, B, R = (blend(M, rho) for M in (a.A, a.B, a.R))
    C, Dd, Ct = (np.asarray(M, float) for M in (a.C, a.Dd, a.Ct))
    N, G, L = (blend(M, rho) for M in (obs.N, obs.G, obs.L))
    T2 = np.asarray(obs.T2, float)
    K = blend(design.controller.K, rho)
    n, p, q, t = A.shape[0], C.shape[0], Dd.shape[1], Ct.shape[0]
    members = []
    if bank:
        for mem in design.bank:
            sel = np.zeros((p - 1, p))
            sel[np.arange(p - 1), np.asarray(mem.sensors).astype(int)] = 1.0
            members.append(
                (
                    blend(mem.N, rho),
                    blend(mem.G, rho),
                    blend(mem.L, rho),
                    np.asarray(mem.T2, float),
                    np.asarray(mem.W, float),
                    np.asarray(mem.C, float),
                    sel,
                )
            )
    dims = tuple(mem[0].shape[0] for mem in members)
    ns = 2 * n + sum(dims) + t
    nu = t + q + p
    offs = np.cumsum([2 * n] + list(dims)).tolist()  # offsets of the members, then of eps
    ie = offs[-1]
    ix, iz = slice(0, n), slice(n, 2 * n)
    # signals as linear maps of [X; U]: y, x_hat, y_t, mu
    yX, yU = np.zeros((p, ns)), np.zeros((p, nu))
    yX[:, ix], yU[:, t : t + q], yU[:, t + q :] = C, Dd, np.eye(p)
    hX, hU = T2 @ yX, T2 @ yU
    hX[:, iz] += np.eye(n)
    Sy, Sz = tracked_map(design)
    tX, tU = Sy @ yX, Sy @ yU
    tX[:, iz] += Sz
    eX = np.zeros((t, ns))
    eX[:, ie:] = np.eye(t)
    Kx, Ke = K[:, :n], K[:, n:]
    mX, mU = Kx @ hX + Ke @ eX, Kx @ hU
    Acl, Bcl = np.zeros((ns, ns)), np.zeros((ns, nu))
    Acl[ix] = B @ mX
    Acl[ix, ix] += A
    Bcl[ix] = B @ mU
    Bcl[ix, t : t + q] += R
    Acl[iz] = G @ mX + L @ yX
    Acl[iz, iz] += N
    Bcl[iz] = G @ mU + L @ yU
    Acl[ie:] = -tX
    Bcl[ie:] = -tU
    Bcl[ie:, :t] += np.eye(t)
    Ccl, Dcl = [np.zeros((t, ns))], [np.zeros((t, nu))]
    Ccl[0][:, ix] = Ct
    for (Nk, Gk, Lk, T2k, Wk, Ck, sel), off, dk in zip(members, offs[:-1], dims):
        rows = slice(off, off + dk)
        Acl[rows] = Gk @ mX + Lk @ sel @ yX
        Acl[rows, rows] += Nk
        Bcl[rows] = Gk @ mU + Lk @ sel @ yU
        F = Wk @ (np.eye(p - 1) - Ck @ T2k) @ sel
        Cr = F @ yX
        Cr[:, rows] -= Wk @ Ck
        Ccl.append(Cr)
        Dcl.append(F @ yU)
    return LoopMatrices(A=Acl, B=Bcl, C=np.vstack(Ccl), D=np.vstack(Dcl), n=n, t=t, q=q, p=p, bank_dims=dims)
