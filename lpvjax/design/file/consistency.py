"""Consistency of a design file's arrays: shapes against the layout and each other, finiteness, structure.

:func:`missing_arrays` (:mod:`lpvjax.design.file`, the file format this module is part of) says whether every array is there; this module says whether
they fit together: a ``bank0_W`` cut to ``(1, 3)``, a ``NaN`` in ``controller_K``, a ``sensor_idx`` that no
longer names the design's sensors or an all-ones ``incidence`` are found here, before a certificate or a
simulation reads them.  The sizes are read from the arrays themselves (``docs/interfaces.md``, section 1):

``h`` vertices (``psi_vertices``), ``n`` states (``A``), ``m`` inputs (``B``), ``p`` sensors (``C``),
``t`` tracked outputs (``Ct``), ``q`` disturbances (``Dd``), ``n_k`` the order of bank member ``k``
(``bank{k}_N``); the residual weightings ``W`` are square (``p`` rows for the main observer, ``p - 1`` for
each member, as the simulator's residual vectors are).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..params import STATE_NAMES

__all__ = ["inconsistencies", "expected_shapes", "RUN_ARRAYS", "RUN_BANK_ARRAYS"]

#: The arrays the simulator runs on (:mod:`lpvjax.sim.prepare`): each must be finite.  The LMI matrices
#: (``P``, ``X``, the bounds ``gamma``) are the certificates' business, and an imported part holds NaN there
#: on purpose (``docs/interop.md``).
RUN_ARRAYS = (
    "psi_vertices",
    "sigma",
    "A",
    "B",
    "R",
    "C",
    "Dd",
    "Ct",
    "sensor_idx",
    "tracked_idx",
    "u_eq",
    "observer_N",
    "observer_G",
    "observer_L",
    "observer_T2",
    "observer_W",
    "controller_K",
    "incidence",
    "yaw_A",
    "yaw_B",
    "yaw_C",
    "yaw_L",
)
#: Each GOS member's arrays the simulator runs on (``bank{k}_<name>``).
RUN_BANK_ARRAYS = ("N", "G", "L", "T2", "W", "C", "Q", "sensors")


def _core_shapes(a: Mapping[str, np.ndarray]) -> dict[str, tuple[int, ...]]:
    """Shapes of the plant, main observer and controller arrays, from the sizes the arrays declare."""
    h = int(np.shape(a["psi_vertices"])[0])
    n, m = (int(v) for v in np.shape(a["B"])[1:3])
    p, q = (int(v) for v in np.shape(a["Dd"]))
    t = int(np.shape(a["Ct"])[0])
    nt = n + t
    return {
        "psi_vertices": (h,),
        "sigma": (),
        "A": (h, n, n),
        "B": (h, n, m),
        "R": (h, n, q),
        "C": (p, n),
        "Dd": (p, q),
        "Ct": (t, n),
        "Dt": (t, q),
        "sensor_idx": (p,),
        "tracked_idx": (t,),
        "u_eq": (m,),
        "disk": (2,),
        "observer_N": (h, n, n),
        "observer_G": (h, n, m),
        "observer_L": (h, n, p),
        "observer_K": (h, n, p),
        "observer_T1": (n, n),
        "observer_T2": (n, p),
        "observer_W": (p, p),
        "observer_Bd": (h, n, q),
        "observer_Cr": (p, n),
        "observer_Dr": (p, q),
        "observer_gamma": (),
        "observer_P": (n, n),
        "incidence": (p, p),
        "controller_K": (h, m, nt),
        "controller_Acl": (h, h, nt, nt),
        "controller_alpha": (),
        "controller_X": (nt, nt),
        "controller_gamma": (),
        "yaw_A": (2, 2),
        "yaw_B": (2, 1),
        "yaw_C": (1, 2),
        "yaw_D": (1, q),
        "yaw_L": (2, 1),
        "yaw_P": (2, 2),
        "yaw_gamma": (),
        "yaw_disk": (2,),
    }


def _bank_shapes(a: Mapping[str, np.ndarray], k: int, h: int, n: int, m: int, p: int, q: int) -> dict:
    """Shapes of GOS member ``k`` (Eq. 34): it reads the ``p - 1`` sensors other than ``k``."""
    nk = int(np.shape(a[f"bank{k}_N"])[-1]) if np.ndim(a[f"bank{k}_N"]) else 0
    s = p - 1  # the sensors it reads, and the residual's size (the simulator's (p, p - 1) residual vectors)
    shapes = {
        "N": (h, nk, nk),
        "G": (h, nk, m),
        "L": (h, nk, s),
        "K": (h, nk, s),
        "T2": (nk, s),
        "W": (s, s),
        "C": (s, nk),
        "Q": (n, nk),
        "sensors": (s,),
        "Bd": (h, nk, q),
        "Cr": (s, nk),
        "Dr": (s, q),
        "gamma": (),
        "P": (nk, nk),
    }
    return {f"bank{k}_{key}": v for key, v in shapes.items()}


def expected_shapes(arrays: Mapping[str, np.ndarray]) -> dict[str, tuple[int, ...]]:
    """Every layout array's expected shape, from the sizes read off ``psi_vertices``, ``B``, ``Dd``, ``Ct``.

    Arrays that are optional in the layout (``observer_K``, ``observer_T1``, ``bank{k}_K``,
    ``controller_gamma``, the yaw observer's) are included; :func:`inconsistencies` checks them when present.
    """
    shapes = _core_shapes(arrays)
    h, n, _ = shapes["A"]
    m, p, q = shapes["u_eq"][0], shapes["C"][0], shapes["Dd"][1]
    for k in range(p):
        if f"bank{k}_N" in arrays:
            shapes.update(_bank_shapes(arrays, k, h, n, m, p, q))
    return shapes


def _structure(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None) -> list[str]:
    """Which sensors the arrays say each part reads, against the design's sensors and the GOS structure."""
    out = []
    p = int(np.shape(arrays["C"])[0])
    for key in ("sensor_idx", "tracked_idx"):
        idx = np.asarray(arrays[key])
        if (
            not np.issubdtype(idx.dtype, np.integer)
            or idx.min(initial=0) < 0
            or idx.max(initial=0) >= len(STATE_NAMES)
        ):
            out.append(f"{key} = {idx.tolist()} is not a list of state indices 0..{len(STATE_NAMES) - 1}")
        elif len(set(idx.tolist())) != idx.size:
            out.append(f"{key} = {idx.tolist()} repeats a state")
    cfg = (meta or {}).get("config") or {}
    for key, names in (("sensor_idx", cfg.get("sensors")), ("tracked_idx", cfg.get("tracked"))):
        if names and all(s in STATE_NAMES for s in names):
            want = [STATE_NAMES.index(s) for s in names]
            if np.asarray(arrays[key]).tolist() != want:
                out.append(
                    f"{key} = {np.asarray(arrays[key]).tolist()} does not name the design's "
                    f"{'sensors' if key == 'sensor_idx' else 'tracked outputs'} {list(names)} (indices {want})"
                )
    for k in range(p):
        got = np.asarray(arrays[f"bank{k}_sensors"]).tolist()
        want = [j for j in range(p) if j != k]
        if got != want:
            out.append(
                f"bank{k}_sensors = {got}: GOS member {k} reads every sensor but {k}, i.e. {want} (Eq. 34)"
            )
    inc = np.asarray(arrays["incidence"], float)
    if inc.shape == (p, p):
        if not np.all((inc == 0) | (inc == 1)):
            out.append("incidence holds values other than 0 and 1 (Table 2 is a 0/1 signature matrix)")
        elif np.any(np.diag(inc) != 0):
            bad = [k for k in range(p) if inc[k, k] != 0]
            out.append(
                f"incidence[k, k] = 1 for k = {bad}: residual k never responds to sensor k, "
                "which its GOS member does not read (Table 2)"
            )
    return out


def inconsistencies(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None = None) -> list[str]:
    """What is wrong with a complete set of design arrays (empty: consistent).

    Call after :func:`~lpvjax.design.file.missing_arrays` found nothing missing.  Checks every array's shape
    against :func:`expected_shapes`, that every array the simulator runs on is finite (:data:`RUN_ARRAYS`), and the structure of :func:`_structure`
    (sensor indices, the GOS members' sensors, the incidence matrix's 0/1 entries and zero diagonal).

    Parameters
    ----------
    arrays : mapping
        The arrays of ``design.npz``.
    meta : mapping, optional
        ``design.json``; when given, ``sensor_idx`` and ``tracked_idx`` are checked against its sensor names.

    Returns
    -------
    list of str
        One phrase per problem, naming the array.
    """
    try:
        shapes = expected_shapes(arrays)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        return [
            f"the sizes cannot be read from psi_vertices, B, Dd, Ct, bank{{k}}_N ({type(exc).__name__}: {exc})"
        ]
    out = []
    for key, want in shapes.items():
        if key in arrays and tuple(np.shape(arrays[key])) != want:
            out.append(f"{key} has shape {tuple(np.shape(arrays[key]))}, expected {want}")
    p = shapes["C"][0]
    run = list(RUN_ARRAYS) + [f"bank{k}_{s}" for k in range(p) for s in RUN_BANK_ARRAYS]
    for key in run:
        v = np.asarray(arrays.get(key, 0.0))
        if v.dtype.kind in "fc" and not np.all(np.isfinite(v)):
            out.append(f"{key} holds {int(np.sum(~np.isfinite(v)))} non-finite entries")
    if out:  # the structure checks index these arrays: only on the right shapes
        return out
    return _structure(arrays, meta)
