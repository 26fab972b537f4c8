"""Export a design as named ``control.StateSpace`` systems (python-control, the ``[control]`` extra).

One system per vertex ``i`` of each part, named ``<part>_v<i>``; every signal is named (``docs/interop.md``):

=========================  ===========================  ===================================  ==================
system                     inputs                       outputs                              states
=========================  ===========================  ===================================  ==================
``plant_v{i}`` (Eq. 4-5)   ``mu_* ; d``                 ``y_<sensor>``                       design states
``observer_v{i}`` (Eq. 6)  ``mu_* ; y_<sensor>``        ``xhat_<state>``                     ``obs_<state>``
``bank{k}_v{i}`` (Eq. 34)  ``mu_* ; y_<sensor> (not k)`` ``r{k}_<sensor>`` ; ``xhat{k}_*``   ``bank{k}_s<j>``
``bank{k}_model_v{i}``     ``mu_* ; d``                 ``y_<sensor> (not k)``               ``zeta{k}_<j>``
``controller_v{i}`` (Eq 9) ``xhat_<state> ; eps_<t>``   ``mu_*``                             (static gain)
``closed_loop_v{i}``       ``w_<t> ; d ; f_<sensor>``   ``track_<t>`` ; ``r{k}_<sensor>``    plant, observers, eps
=========================  ===========================  ===================================  ==================

``mu_*`` is the design-input deviation ``mu - u_eq`` (``mu_u1, mu_vx, mu_vy, mu_u4`` in heading coordinates),
``y`` the measured sensors, ``d`` the disturbance, ``f`` additive sensor faults.  ``bank{k}_model_v{i}`` is the
quotient model member ``k`` is designed on (``zeta = Q_k^T xi``); ``xhat{k} = Q_k (z^k + T2^k y^k)``.  python-control
systems cannot be pickled (0.10), so :func:`save_systems` writes an ``.npz`` of matrices and names that
:func:`load_systems` (or the snippet in ``docs/interop.md``) turns back into systems.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..choices import Coordinates
from ..errors import DesignFileError
from ..io import atomic_savez
from .control_names import (
    estimate_outputs,
    input_names,
    require_control,
    residual_outputs,
    sensor_inputs,
    state_names,
)
from .file import Design
from .loop import closed_loop

__all__ = [
    "plant_systems",
    "observer_systems",
    "bank_systems",
    "bank_models",
    "controller_systems",
    "closed_loop_systems",
    "to_control",
    "save_systems",
    "load_systems",
]


def _meta(design: Design) -> tuple[Design, str, list[str], list[str]]:
    a, meta = design, design.meta
    coords = meta.get("coordinates", meta.get("config", {}).get("coordinates", Coordinates.HEADING))
    return a, coords, list(meta["sensors"]), list(meta["tracked"])


def _ss(ct, A, B, C, D, name, inputs, outputs, states=()):
    n = np.shape(A)[0]
    return ct.ss(
        np.asarray(A, float),
        np.asarray(B, float),
        np.asarray(C, float),
        np.asarray(D, float),
        0,
        inputs=list(inputs),
        outputs=list(outputs),
        states=list(states) if n else None,
        name=name,
    )


def plant_systems(design) -> list:
    """Vertex models (Eq. 4-5): ``xi' = A_i xi + B_i mu~ + R d``, ``y = C xi + D_d d``, one per vertex."""
    ct = require_control()
    a, coords, sensors, _ = _meta(design)
    m, q = a.model.B.shape[2], a.model.R.shape[2]
    ins = input_names(coords) + (["d"] if q == 1 else [f"d{j}" for j in range(q)])
    return [
        _ss(
            ct,
            a.model.A[i],
            np.hstack([a.model.B[i], a.model.R[i]]),
            a.model.C,
            np.hstack([np.zeros((len(sensors), m)), a.model.Dd]),
            f"plant_v{i}",
            ins,
            sensor_inputs(sensors),
            state_names(coords),
        )
        for i in range(a.model.A.shape[0])
    ]


def observer_systems(design, residual: bool = False) -> list:
    """Main observer per vertex (Eq. 6-7): ``z' = N_i z + G_i mu~ + L_i y``, ``x_hat = z + T2 y``.

    Parameters
    ----------
    residual : bool
        Also output the main observer's residual ``r = W (y - C x_hat)`` (``r_<sensor>``).
    """
    ct = require_control()
    a, coords, sensors, _ = _meta(design)
    n, m, p = a.observer.N.shape[1], a.model.B.shape[2], len(sensors)
    C, D = np.eye(n), np.hstack([np.zeros((n, m)), a.observer.T2])
    outs = estimate_outputs(coords)
    if residual:
        W, Cy = a.observer.W, a.model.C
        C = np.vstack([C, -W @ Cy])
        D = np.vstack([D, np.hstack([np.zeros((p, m)), W @ (np.eye(p) - Cy @ a.observer.T2)])])
        outs = outs + [f"r_{s}" for s in sensors]
    return [
        _ss(
            ct,
            a.observer.N[i],
            np.hstack([a.observer.G[i], a.observer.L[i]]),
            C,
            D,
            f"observer_v{i}",
            input_names(coords) + sensor_inputs(sensors),
            outs,
            [f"obs_{s}" for s in state_names(coords)],
        )
        for i in range(a.observer.N.shape[0])
    ]


def _member_sensors(a: Design, sensors: list[str], k: int) -> list[str]:
    return [sensors[int(j)] for j in np.asarray(a.bank[k].sensors)]


def bank_systems(design, k: int) -> list:
    """Bank member ``k`` per vertex (Eq. 34-35): outputs its residual ``r^k`` and its estimate ``xhat{k}``."""
    ct = require_control()
    a, coords, sensors, _ = _meta(design)
    mem = a.bank[k]
    N, G, L, T2, W, Ck, Q = mem.N, mem.G, mem.L, mem.T2, mem.W, mem.C, mem.Q
    used = _member_sensors(a, sensors, k)
    nk, m, pk = N.shape[1], G.shape[2], len(used)
    Cout = np.vstack([-W @ Ck, Q])
    Dout = np.vstack(
        [
            np.hstack([np.zeros((pk, m)), W @ (np.eye(pk) - Ck @ T2)]),
            np.hstack([np.zeros((Q.shape[0], m)), Q @ T2]),
        ]
    )
    outs = residual_outputs(k, used) + estimate_outputs(coords, f"xhat{k}")
    return [
        _ss(
            ct,
            N[i],
            np.hstack([G[i], L[i]]),
            Cout,
            Dout,
            f"bank{k}_v{i}",
            input_names(coords) + sensor_inputs(used),
            outs,
            [f"bank{k}_s{j}" for j in range(nk)],
        )
        for i in range(N.shape[0])
    ]


def bank_models(design, k: int) -> list:
    """The quotient model member ``k`` is designed on: ``zeta = Q_k^T xi`` (docs/design.md, GOS bank)."""
    ct = require_control()
    a, coords, sensors, _ = _meta(design)
    Q, sel = a.bank[k].Q, np.asarray(a.bank[k].sensors).astype(int)
    used = _member_sensors(a, sensors, k)
    m = a.model.B.shape[2]
    return [
        _ss(
            ct,
            Q.T @ a.model.A[i] @ Q,
            np.hstack([Q.T @ a.model.B[i], Q.T @ a.model.R[i]]),
            a.model.C[sel] @ Q,
            np.hstack([np.zeros((len(sel), m)), a.model.Dd[sel]]),
            f"bank{k}_model_v{i}",
            input_names(coords) + ["d"],
            sensor_inputs(used),
            [f"zeta{k}_{j}" for j in range(Q.shape[1])],
        )
        for i in range(a.model.A.shape[0])
    ]


def controller_systems(design) -> list:
    """Controller per vertex (Eq. 9): the static gain ``mu~ = K_i [x_hat; eps]``."""
    ct = require_control()
    a, coords, _, tracked = _meta(design)
    K = a.controller.K
    ins = estimate_outputs(coords) + [f"eps_{s}" for s in tracked]
    return [
        _ss(
            ct,
            np.zeros((0, 0)),
            np.zeros((0, K.shape[2])),
            np.zeros((K.shape[1], 0)),
            K[i],
            f"controller_v{i}",
            ins,
            input_names(coords),
        )
        for i in range(K.shape[0])
    ]


def closed_loop_systems(design, bank: bool = True) -> list:
    """The linear closed loop per vertex (:func:`lpvjax.design.loop.closed_loop`), inputs ``[w; d; f]``."""
    ct = require_control()
    a, coords, sensors, tracked = _meta(design)
    h = a.model.A.shape[0]
    out = []
    for i in range(h):
        lm = closed_loop(a, np.eye(h)[i], bank=bank)
        states = (
            list(state_names(coords))
            + [f"obs_{s}" for s in state_names(coords)]
            + [f"bank{k}_s{j}" for k, dk in enumerate(lm.bank_dims) for j in range(dk)]
            + [f"eps_{s}" for s in tracked]
        )
        ins = (
            [f"w_{s}" for s in tracked]
            + (["d"] if lm.q == 1 else [f"d{j}" for j in range(lm.q)])
            + [f"f_{s}" for s in sensors]
        )
        outs = [f"track_{s}" for s in tracked]
        for k in range(len(lm.bank_dims)):
            outs += residual_outputs(k, _member_sensors(a, sensors, k))
        out.append(_ss(ct, lm.A, lm.B, lm.C, lm.D, f"closed_loop_v{i}", ins, outs, states))
    return out


def to_control(design, bank: bool = True) -> dict:
    """Every exported system of a design, by name (``plant_v0``, ``observer_v0``, ``bank0_v0``, ...).

    Raises
    ------
    ConfigError
        python-control is not installed (``pip install 'lpvjax[control]'``).
    """
    systems = plant_systems(design) + observer_systems(design) + controller_systems(design)
    if bank:
        for k in range(design.p):
            systems += bank_systems(design, k) + bank_models(design, k)
    systems += closed_loop_systems(design, bank=bank)
    return {s.name: s for s in systems}


def save_systems(systems: dict, path: str | Path) -> Path:
    """Write named systems to ``path`` (``.npz``): ``<name>.A/.B/.C/.D`` and an index of names (JSON).

    The file needs neither pickle nor lpvjax to read (``docs/interop.md`` has a ten-line loader).
    """
    arrays, index = {}, {}
    for name, s in systems.items():
        for key in ("A", "B", "C", "D"):
            arrays[f"{name}.{key}"] = np.asarray(getattr(s, key), float)
        index[name] = {
            "inputs": list(s.input_labels),
            "outputs": list(s.output_labels),
            "states": list(s.state_labels) if s.nstates else [],
        }
    arrays["__index__"] = np.array(json.dumps(index))
    path = Path(path)
    atomic_savez(path, **arrays)
    return path


def load_systems(path: str | Path) -> dict:
    """Read a :func:`save_systems` file back into ``{name: control.StateSpace}``."""
    ct = require_control()
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            index = json.loads(str(z["__index__"]))
            return {
                name: _ss(
                    ct,
                    z[f"{name}.A"],
                    z[f"{name}.B"],
                    z[f"{name}.C"],
                    z[f"{name}.D"],
                    name,
                    lab["inputs"],
                    lab["outputs"],
                    lab["states"],
                )
                for name, lab in index.items()
            }
    except (OSError, ValueError, KeyError) as exc:
        raise DesignFileError(
            f"cannot read exported systems {path}: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
