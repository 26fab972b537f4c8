"""Fault directions of the GOS bank (Eq. 34-35), from the arrays of a saved design (no cvxpy).

A bias ``b`` on sensor ``j`` makes residual ``k`` jump at onset by ``V[k, j] |b|``: the residual of member
``k`` is ``r^k = W^k (y^k - C^k (zeta^k + T2^k y^k))``, whose direct feedthrough of ``y^k`` is
``W^k (I - C^k T2^k)``; ``V[k, k] = 0`` because member ``k`` does not read sensor ``k``.  The directional
isolation rule (:mod:`lpvjax.evaluate.rules`) and the on-line supervisor (:mod:`lpvjax.sim.supervisor`)
both read these directions.
"""

from __future__ import annotations

import numpy as np

from .kinematic import directions as kinematic_directions

__all__ = ["fault_directions"]


def fault_directions(arrays) -> np.ndarray:
    """``V (p, p)``: jump of residual ``k`` (rows) at the onset of a unit bias on sensor ``j`` (columns)."""
    if "kinematic_W" in arrays:  # the IMU-driven residual generator (lpvjax.design.kinematic)
        return kinematic_directions(np.asarray(arrays["kinematic_W"], float))
    p = int(np.asarray(arrays["C"]).shape[0])
    V = np.zeros((p, p))
    for k in range(p):
        W, Ck, T2k = (np.asarray(arrays[f"bank{k}_{s}"], float) for s in ("W", "C", "T2"))
        sel = [int(i) for i in np.asarray(arrays[f"bank{k}_sensors"])]
        M = W @ (np.eye(len(sel)) - Ck @ T2k)  # feedthrough of y^k into r^k
        for col, j in enumerate(sel):
            V[k, j] = float(np.linalg.norm(M[:, col]))
    return V
