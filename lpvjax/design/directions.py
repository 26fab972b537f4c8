"""Fault directions of the GOS bank (Eq. 34-35), from a saved design (no cvxpy).

A bias ``b`` on sensor ``j`` makes residual ``k`` jump at onset by ``V[k, j] |b|``: the residual of member
``k`` is ``r^k = W^k (y^k - C^k (zeta^k + T2^k y^k))``, whose direct feedthrough of ``y^k`` is
``W^k (I - C^k T2^k)``; ``V[k, k] = 0`` because member ``k`` does not read sensor ``k``.  The directional
isolation rule (:mod:`lpvjax.evaluate.rules`) and the on-line supervisor (:mod:`lpvjax.sim.blocks.supervisor`)
both read these directions.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .file import Design, as_design
from .kinematic import directions as kinematic_directions

__all__ = ["fault_directions"]


def fault_directions(design: Design | Mapping[str, Any]) -> np.ndarray:
    """``V (p, p)``: jump of residual ``k`` (rows) at the onset of a unit bias on sensor ``j`` (columns).

    ``design``: a :class:`~lpvjax.design.file.Design` (or what :func:`~lpvjax.design.file.as_design` reads).
    """
    d = as_design(design)
    if d.kinematic is not None:  # the IMU-driven residual generator (lpvjax.design.kinematic)
        return kinematic_directions(np.asarray(d.kinematic.W, float))
    p = d.p
    V = np.zeros((p, p))
    for k, mem in enumerate(d.bank):
        W, Ck, T2k = (np.asarray(v, float) for v in (mem.W, mem.C, mem.T2))
        sel = mem.selection
        M = W @ (np.eye(len(sel)) - Ck @ T2k)  # feedthrough of y^k into r^k
        for col, j in enumerate(sel):
            V[k, j] = float(np.linalg.norm(M[:, col]))
    return V
