"""Build a design from python-control systems: observers, bank members and a controller designed elsewhere.

``from_control(base, observer=..., bank=..., controller=...)`` replaces parts of a base lpvjax design (e.g. the
nominal one) with user-supplied ``control.StateSpace`` systems and returns a :class:`Design` the simulator runs
unchanged; ``import_file(USER.py, base)`` reads them from a Python file (the contract of ``lpvjax
import-control``, ``docs/interop.md``).  Signals are matched by name when the system names them (the names of
:mod:`lpvjax.design.control_export`, or the bare sensor / state / input names), else by position.

Coordinate transform (an observer given as ``z' = A_o z + B_mu mu~ + B_y y``, ``x_hat = C_o z + D_y y``):
the simulator needs ``x_hat = z + T2 y``, so with ``z_s = C_o z`` (``C_o`` invertible)::

    N = C_o A_o C_o^-1,  G = C_o B_mu,  L = C_o B_y,  T2 = D_y        (and K := L - N T2, T1 := I - T2 C)

which leaves the observer's input-output behaviour unchanged.  A bank member (an estimate of the state modulo
what the sensors it reads cannot see) gives ``x_hat^k = C_o z + D_y y^k`` with ``C_o`` (n x n_k) of full column
rank: ``C_o = Q S`` (Q orthonormal, the base member's quotient basis when it spans the same space), ``z_s = S z``,
``T2 = Q^T D_y`` (``D_y`` must lie in the range of ``C_o``).  Per-vertex systems are blended in these
coordinates, whatever realization each came in.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..choices import Coordinates
from ..errors import CertificateError, ConfigError
from ..io import versions
from .certificates import UNBIASED_RTOL, augmented_closed_loops, verify_arrays
from .control_names import (
    DESIGN_INPUT_NAMES,
    estimate_outputs,
    input_names,
    is_default_label,
    require_control,
    residual_outputs,
    sensor_inputs,
    state_names,
)
from .file import Design
from .loop import error_system
from .parts import ControllerDesign, MemberDesign, ObserverDesign

__all__ = ["from_control", "import_file", "bank_incidence", "COND_MAX"]

#: Largest condition number of an output map C_o accepted (beyond it the transform is numerically meaningless).
COND_MAX = 1e10


def _vertex_list(obj, h: int, what: str) -> list:
    seq = list(obj) if isinstance(obj, (list, tuple)) else [obj]
    if len(seq) == 1:
        return seq * h
    if len(seq) != h:
        raise ConfigError(
            f"{what}: got {len(seq)} systems, the base design has {h} vertices (give one system "
            "for every vertex, or one per vertex)"
        )
    return seq


def _statespace(ct, sys_, what: str):
    if isinstance(sys_, np.ndarray) and sys_.ndim == 2:  # a static gain given as a matrix
        return ct.ss(
            np.zeros((0, 0)),
            np.zeros((0, np.shape(sys_)[1])),
            np.zeros((np.shape(sys_)[0], 0)),
            np.asarray(sys_, float),
        )
    if not isinstance(sys_, ct.StateSpace):
        hint = "; convert it with control.ss(sys)" if isinstance(sys_, ct.TransferFunction) else ""
        raise ConfigError(f"{what}: expected a control.StateSpace, got {type(sys_).__name__}{hint}")
    if sys_.dt not in (0, None):
        raise ConfigError(
            f"{what}: is discrete-time (dt={sys_.dt}); give a continuous-time system (dt=0), the "
            "simulator integrates the observers itself (docs/simulator.md)"
        )
    for key in ("A", "B", "C", "D"):
        if not np.all(np.isfinite(np.asarray(getattr(sys_, key), float))):
            raise ConfigError(f"{what}: matrix {key} has non-finite entries")
    return sys_


def _order(
    labels: Sequence[str],
    expected: Sequence[str],
    aliases: dict[str, str],
    what: str,
    side: str,
    extra: Sequence[str] = (),
) -> np.ndarray:
    """Positions in ``labels`` of each ``expected`` signal (by name when named, else by position)."""
    labels = list(labels)
    if all(is_default_label(s) for s in labels):
        if len(labels) != len(expected) and len(labels) != len(expected) + len(extra):
            raise ConfigError(
                f"{what}: has {len(labels)} {side}, expected {len(expected)} ({', '.join(expected)})"
            )
        return np.arange(len(expected))
    canon = [aliases.get(s, s) for s in labels]
    unknown = [s for s, c in zip(labels, canon) if c not in expected and c not in extra]
    if unknown:
        raise ConfigError(f"{what}: unknown {side} {unknown}; expected {', '.join(expected)} (in any order)")
    missing = [s for s in expected if s not in canon]
    dup = sorted({c for c in canon if canon.count(c) > 1})
    if missing or dup:
        raise ConfigError(
            f"{what}: {side} "
            + (f"lack {missing}" if missing else f"repeat {dup}")
            + f"; expected {', '.join(expected)}"
        )
    return np.array([canon.index(s) for s in expected])


def _io_aliases(coords: str, sensors: Sequence[str], prefix: str = "xhat") -> dict[str, dict[str, str]]:
    mu = input_names(coords)
    ins = {bare: full for bare, full in zip(DESIGN_INPUT_NAMES[coords], mu)}
    ins.update({s: f"y_{s}" for s in sensors})
    outs = {s: f"{prefix}_{s}" for s in state_names(coords)}
    if prefix != "xhat":
        outs.update({f"xhat_{s}": f"{prefix}_{s}" for s in state_names(coords)})
    return {"in": ins, "out": outs}


def _observer_parts(ct, sys_, what, coords, sensors, m, n, prefix="xhat", extra_out=()):
    """``(A_o, B_mu, B_y, C_o, D_y)`` of a user observer, inputs and outputs in the design's order."""
    sys_ = _statespace(ct, sys_, what)
    al = _io_aliases(coords, sensors, prefix)
    ins = input_names(coords) + sensor_inputs(sensors)
    ii = _order(sys_.input_labels, ins, al["in"], what, "inputs")
    outs = estimate_outputs(coords, prefix)
    oi = _order(sys_.output_labels, outs, al["out"], what, "outputs", extra=extra_out)
    A = np.asarray(sys_.A, float)
    B, C, D = (np.asarray(v, float) for v in (sys_.B, sys_.C, sys_.D))
    B, D = B[:, ii], D[:, ii]
    C, D = C[oi], D[oi]
    if np.abs(D[:, :m]).max(initial=0.0) > 0:
        raise ConfigError(
            f"{what}: matrix D has a feedthrough from mu to the estimate (max |D| = "
            f"{np.abs(D[:, :m]).max():.3g}); the simulator's estimate is x_hat = z + T2 y, so it must be 0"
        )
    if A.shape[0] == 0:
        raise ConfigError(f"{what}: has no states; an observer is a dynamic system")
    return A, B[:, :m], B[:, m:], C, D[:, m:]


def _main_observer(ct, systems, base: Design, coords, sensors) -> ObserverDesign:
    a = base.model
    h, n, m = a.B.shape
    N, G, L, T2 = [], [], [], []
    for i, s in enumerate(_vertex_list(systems, h, "observer")):
        what = f"observer (vertex {i})"
        Ao, Bmu, By, Co, Dy = _observer_parts(ct, s, what, coords, sensors, m, n)
        if Co.shape != (n, n):
            raise ConfigError(
                f"{what}: matrix C is {Co.shape[0]}x{Co.shape[1]}, expected {n}x{n}: the main observer "
                "must be full-order with an invertible output map (give a full-order realization)"
            )
        if np.linalg.cond(Co) > COND_MAX:
            raise ConfigError(
                f"{what}: matrix C (the output map to x_hat) is singular (condition "
                f"{np.linalg.cond(Co):.3g}); give a full-order realization with invertible C"
            )
        Ci = np.linalg.inv(Co)
        N.append(Co @ Ao @ Ci)
        G.append(Co @ Bmu)
        L.append(Co @ By)
        T2.append(Dy)
    _same_t2(T2, "observer")
    N, G, L, T2 = np.stack(N), np.stack(G), np.stack(L), T2[0]
    C, Dd, W = (np.asarray(v, float) for v in (a.C, a.Dd, base.observer.W))
    Bd, Cr, Dr = error_system(a.R, C, Dd, N, L, T2, W)
    return dataclasses.replace(
        base.observer,
        N=N,
        G=G,
        L=L,
        T2=T2,
        K=L - N @ T2,
        T1=np.eye(n) - T2 @ C,
        Bd=Bd,
        Cr=Cr,
        Dr=Dr,
        gamma=np.array(np.nan),
        P=np.full((n, n), np.nan),
    )


def _same_t2(T2: list, what: str) -> None:
    dev = max(float(np.abs(t - T2[0]).max(initial=0.0)) for t in T2)
    if dev > 1e-12 * max(1.0, float(np.abs(T2[0]).max(initial=0.0))):
        raise ConfigError(
            f"{what}: the feedthrough D from y to the estimate (T2) differs between vertices by {dev:.3g}; "
            "the simulator needs one T2 (x_hat = z + T2 y)"
        )


def _member(ct, systems, base: Design, coords, sensors, k: int) -> MemberDesign:
    a, mem = base.model, base.bank[k]
    h, n, m = a.B.shape
    sel = np.asarray(mem.sensors, int)
    used = [sensors[j] for j in sel]
    Qb = np.asarray(mem.Q, float)
    parts = []
    for i, s in enumerate(_vertex_list(systems, h, f"bank member {k} (without {sensors[k]!r})")):
        what = f"bank member {k} (without {sensors[k]!r}, vertex {i})"
        parts.append(
            (what,)
            + _observer_parts(
                ct, s, what, coords, used, m, n, f"xhat{k}", extra_out=residual_outputs(k, used)
            )
        )
    what0, _, _, _, C0, _ = parts[0]
    nk = C0.shape[1]
    if np.linalg.matrix_rank(C0) < nk or np.linalg.cond(C0) > COND_MAX:
        raise ConfigError(
            f"{what0}: matrix C (the output map to the estimate, {n}x{nk}) does not have full column "
            "rank; give a minimal realization"
        )
    if nk == n:
        Q = np.eye(n)
    elif Qb.shape[1] == nk and np.linalg.norm(C0 - Qb @ (Qb.T @ C0)) <= 1e-9 * np.linalg.norm(C0):
        Q = Qb  # the base member's quotient: the round trip gives back its arrays
    else:
        Q = np.linalg.qr(C0)[0]
    N, G, L, T2 = [], [], [], []
    for what, Ao, Bmu, By, Co, Dy in parts:
        if Co.shape[1] != nk:
            raise ConfigError(
                f"{what}: has {Co.shape[1]} states, vertex 0 has {nk}; give every vertex in one quotient"
            )
        out_of = [
            float(np.linalg.norm(M - Q @ (Q.T @ M))) / max(1.0, float(np.linalg.norm(M))) for M in (Co, Dy)
        ]
        if out_of[0] > 1e-9:
            raise ConfigError(
                f"{what}: matrix C spans another subspace than vertex 0's (deviation {out_of[0]:.3g}); "
                "every vertex must estimate the same quotient"
            )
        if out_of[1] > 1e-9:
            raise ConfigError(
                f"{what}: matrix D (y to the estimate) leaves the range of C (deviation {out_of[1]:.3g}); "
                "the estimate must be Q (z + T2 y)"
            )
        S = Q.T @ Co
        Si = np.linalg.inv(S)
        N.append(S @ Ao @ Si)
        G.append(S @ Bmu)
        L.append(S @ By)
        T2.append(Q.T @ Dy)
    _same_t2(T2, f"bank member {k}")
    N, G, L, T2 = np.stack(N), np.stack(G), np.stack(L), T2[0]
    Cs, Dk, W = (
        np.asarray(a.C, float)[sel],
        np.asarray(a.Dd, float)[sel],
        np.asarray(mem.W, float),
    )
    Bd, Cr, Dr = error_system(a.R, Cs, Dk, N, L, T2, W, Q)
    return MemberDesign(
        N=N,
        G=G,
        L=L,
        K=L - N @ T2,
        T2=T2,
        W=W,
        C=Cs @ Q,
        Q=Q,
        sensors=sel,
        Bd=Bd,
        Cr=Cr,
        Dr=Dr,
        gamma=np.array(np.nan),
        P=np.full((nk, nk), np.nan),
    )


def _controller(ct, systems, base: Design, coords, tracked) -> ControllerDesign:
    a = base.model
    h, n, m = a.B.shape
    t = len(tracked)
    mu = input_names(coords)
    ins = estimate_outputs(coords) + [f"eps_{s}" for s in tracked]
    al_in = {s: f"xhat_{s}" for s in state_names(coords)}
    al_out = dict(zip(DESIGN_INPUT_NAMES[coords], mu))
    if isinstance(systems, np.ndarray) and systems.ndim == 3:
        systems = list(systems)
    Ks = []
    for i, s in enumerate(_vertex_list(systems, h, "controller")):
        what = f"controller (vertex {i})"
        s = _statespace(ct, s, what)
        if s.nstates:
            raise ConfigError(
                f"{what}: has {s.nstates} states; the loop's controller is a static gain on "
                "[x_hat; eps] (Eq. 9, the comparator-integrator supplies eps)"
            )
        D = np.asarray(s.D, float)
        ii = _order(s.input_labels, ins, al_in, what, "inputs")
        oi = _order(s.output_labels, mu, al_out, what, "outputs")
        if D.shape != (m, n + t):
            raise ConfigError(
                f"{what}: matrix D is {D.shape[0]}x{D.shape[1]}, expected {m}x{n + t} (mu from [x_hat; eps])"
            )
        Ks.append(D[oi][:, ii])
    K = np.stack(Ks)
    return dataclasses.replace(
        base.controller,
        K=K,
        Acl=augmented_closed_loops(a.A, a.B, a.Ct, K),
        X=np.full((n + t, n + t), np.nan),
        gamma=np.array(np.nan),
    )


def bank_incidence(bank: Sequence[MemberDesign], tol: float = 1e-6) -> np.ndarray:
    """Table 2 from the bank: ``[r, k] = 1`` when residual r responds to a fault on sensor k.

    The transfer ``W^r [(I - C^r T2^r) e_k - C^r (sI - N^r)^-1 L^r e_k]`` (docs/design.md, GOS bank), its peak
    over a frequency grid and every vertex above ``tol``.
    """
    p = len(bank)
    omega = np.concatenate([[0.0], np.logspace(-3, 3, 61)])
    inc = np.zeros((p, p))
    for r, mem in enumerate(bank):
        N, L, T2, W, C = (np.asarray(v, float) for v in (mem.N, mem.L, mem.T2, mem.W, mem.C))
        sel = mem.selection
        nk, pk = N.shape[1], len(sel)
        for pos, k in enumerate(sel):
            e = np.eye(pk)[pos]
            peak = 0.0
            for Ni, Li in zip(N, L):
                for w in omega:
                    X = np.linalg.solve(1j * w * np.eye(nk) - Ni, Li @ e)
                    peak = max(peak, float(np.abs(W @ ((np.eye(pk) - C @ T2) @ e - C @ X)).max()))
            inc[r, k] = 1.0 if peak > tol else 0.0
    return inc


def from_control(
    base: Design, observer=None, bank=None, controller=None, *, pole_disk=None, source: dict | None = None
) -> Design:
    """A design whose observer, bank members and/or controller come from python-control systems.

    Parameters
    ----------
    base : Design
        Supplies the model, the parts not given, the residual weights ``W`` and the yaw observer.
    observer : control.StateSpace or sequence of them, optional
        The main observer: inputs ``[mu~; y]`` (``mu_u1, mu_vx, mu_vy, mu_u4, y_x, y_y, y_z, y_psi`` in heading
        coordinates), outputs the 12 state estimates; one system for every vertex or one per vertex.
    bank : dict or sequence, optional
        Bank members by sensor name or index (``{"x": sys}``) or a sequence of ``p`` (``None``: from the base):
        inputs ``[mu~; y^k]``, outputs the 12 state estimates (``xhat{k}_*``; residual outputs ``r{k}_*`` are
        ignored, the residual is ``W^k (y^k - C^k x_hat^k)``).
    controller : control.StateSpace, ndarray or sequence, optional
        Static gain ``mu~ = K [x_hat; eps]``, ``(m, n + t)``.
    pole_disk : (centre, radius), optional
        A pole region the imported observers must satisfy (else their disk check is not applicable).
    source : dict, optional
        Provenance recorded in ``design.json`` (e.g. the file).

    Raises
    ------
    ConfigError
        A system of the wrong kind, shape or names (one line naming the system and the matrix), or
        python-control is missing.
    CertificateError
        An imported part fails a check that applies (observer condition, stability, pole region, closed loop).
    """
    ct = require_control()
    if observer is None and bank is None and controller is None:
        raise ConfigError("import: no observer, bank member or controller given; nothing to import")
    meta = dict(base.meta)
    coords = meta.get("coordinates", Coordinates.HEADING)
    sensors, tracked = list(meta["sensors"]), list(meta["tracked"])
    new_observer, new_bank, new_controller = base.observer, list(base.bank), base.controller
    parts: list[str] = []
    if observer is not None:
        new_observer = _main_observer(ct, observer, base, coords, sensors)
        parts.append("observer")
    for k, sys_k in _bank_items(bank, sensors):
        new_bank[k] = _member(ct, sys_k, base, coords, sensors, k)
        parts.append(f"bank{k}")
    if controller is not None:
        new_controller = _controller(ct, controller, base, coords, tracked)
        parts.append("controller")
    prev = [] if base.imported is None else [str(s) for s in np.atleast_1d(base.imported)]
    parts_all = sorted(set(prev) | set(parts), key=lambda s: (s != "observer", s))
    disk = np.full(2, np.nan) if pole_disk is None else np.asarray(pole_disk, float)
    if disk.shape != (2,) or (pole_disk is not None and not (disk[1] > 0 and np.all(np.isfinite(disk)))):
        raise ConfigError(f"pole_disk must be (centre, radius) with radius > 0, got {pole_disk!r}")
    inc = bank_incidence(new_bank)
    design = dataclasses.replace(
        base,
        observer=new_observer,
        bank=tuple(new_bank),
        controller=new_controller,
        incidence=inc,
        imported=np.array(parts_all),
        imported_disk=disk,
        meta=meta,
        path=None,
        origin="",
    )
    rep = verify_arrays(design.arrays)
    if not rep.ok:
        bad = [c for c in rep.checks if c.applicable and not c.ok]
        raise CertificateError(
            "imported design fails "
            + "; ".join(f"{c.name} ({c.detail}: {c.value:.4g} vs {c.bound:.4g})" for c in bad)
        )
    meta.update(_meta_update(meta, design, rep, parts, parts_all, inc, sensors, base, source, ct))
    # the base's LMI numbers do not describe imported parts: dropped, not carried over
    stale = ["design_hash", "wall_seconds"]
    if "observer" in parts_all:
        stale += ["gamma", "feedthrough_bound"]
    if "controller" in parts_all:
        stale += ["gamma_c", "gamma_c_dc_lower_bound", "controller_cond_X"]
    for key in stale:
        meta.pop(key, None)
    return design


def _bank_items(bank, sensors) -> list[tuple[int, Any]]:
    if bank is None:
        return []
    if isinstance(bank, dict):
        items = []
        for key, sys_k in bank.items():
            k = sensors.index(key) if key in sensors else key
            if not isinstance(k, (int, np.integer)) or not 0 <= int(k) < len(sensors):
                raise ConfigError(
                    f"bank: unknown member {key!r}; name it by the sensor it leaves out "
                    f"({', '.join(sensors)}) or its index"
                )
            items.append((int(k), sys_k))
        return sorted(items, key=lambda kv: kv[0])
    seq = list(bank)
    if len(seq) != len(sensors):
        raise ConfigError(
            f"bank: got {len(seq)} members, the design has {len(sensors)} sensors (one member per "
            "sensor; None keeps the base's)"
        )
    return [(k, s) for k, s in enumerate(seq) if s is not None]


def _meta_update(meta, design: Design, rep, parts, parts_all, inc, sensors, base, source, ct) -> dict:
    from .bank import isolability  # the same definition as the synthesis' (loads cvxpy: offline only)

    iso = isolability(inc)
    na = {c.name: c.detail for c in rep.checks if not c.applicable}
    bank_meta = [dict(b) for b in meta.get("bank", [{"excluded": s} for s in sensors])]
    for k, b in enumerate(bank_meta):
        if f"bank{k}" in parts_all:
            b.update({"dim": design.bank[k].dim, "gamma": None, "imported": True})
    hinf = {c.name[:-5]: c.value for c in rep.checks if c.name.endswith("_hinf")}
    prov = dict(meta.get("provenance") or {})
    history = list(prov.get("history", [])) + (
        [{k: v for k, v in prov.items() if k != "history"}] if prov else []
    )
    prov = {
        "source": "python-control",
        "imported": parts,
        "parts_imported": parts_all,
        "from_base": [
            s
            for s in ["observer"] + [f"bank{k}" for k in range(len(sensors))] + ["controller"]
            if s not in parts_all
        ],
        "base": {"path": str(base.path) if base.path else base.origin or None, "design_hash": base.hash},
        "control_version": ct.__version__,
        "unbiased_rtol": UNBIASED_RTOL,
        "transform": "x_hat = C_o z + D_y y -> z_s = C_o z: N = C_o A_o C_o^-1, G = C_o B_mu, L = C_o B_y, "
        "T2 = D_y (bank: C_o = Q S, z_s = S z, T2 = Q^T D_y); docs/interop.md",
        **(source or {}),
    }
    if history:
        prov["history"] = history
    out = {
        "provenance": prov,
        "certificates": rep.as_list(),
        "certificates_ok": rep.ok,
        "certificates_not_applicable": na,
        "hinf_sweep": hinf,
        "incidence": inc.tolist(),
        "isolability": {k: [sensors[i] for i in v] for k, v in iso.items()},
        "bank": bank_meta,
        "versions": versions(),
    }
    if "observer" in parts_all:
        N0 = design.observer.N[0]
        out["observer_eigs"] = {
            "max_real": float(np.linalg.eigvals(N0).real.max()),
            "min_real": float(np.linalg.eigvals(N0).real.min()),
        }
    out["not_applicable"] = (
        {"gamma": "imported observer: no LMI H-infinity bound"} if "observer" in parts_all else {}
    )
    if "controller" in parts_all:
        out["not_applicable"]["gamma_c"] = "imported controller: no LMI bounded-real bound"
    return out


def import_file(path: str | Path, base: Design, **kwargs) -> Design:
    """Import the systems a Python file defines (the ``lpvjax import-control`` contract, ``docs/interop.md``).

    The file defines ``systems(base)``, called with the base design's exported systems (a dict,
    :func:`lpvjax.design.control_export.to_control`, plus ``"design"``: the base :class:`Design`), returning a
    dict with any of ``observer``, ``bank``, ``controller`` (and optionally ``pole_disk``); or it defines
    those names at module level.
    """
    require_control()
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"import-control: {path} is not a file (a Python file defining systems(base))")
    name = f"_lpvjax_user_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"import-control: {path} cannot be loaded as a Python file (name it *.py)")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.resolve().parent))
    try:
        spec.loader.exec_module(mod)
        if hasattr(mod, "systems"):
            from .control_export import to_control

            exported = to_control(base)
            exported["design"] = base
            got = mod.systems(exported)
        else:
            got = {
                k: getattr(mod, k) for k in ("observer", "bank", "controller", "pole_disk") if hasattr(mod, k)
            }
    except ConfigError:
        raise
    except SystemExit as exc:  # sys.exit() in the user's file: not an exit of lpvjax, an error of the file
        raise ConfigError(
            f"import-control: {path} called sys.exit({exc.code!r}) (SystemExit) instead of defining "
            "systems(base) or observer/bank/controller; remove the exit"
        ) from None
    except Exception as exc:  # the user's code: one line naming the file
        raise ConfigError(
            f"import-control: {path} raised {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    finally:
        sys.path.remove(str(path.resolve().parent))
    if not isinstance(got, dict):
        raise ConfigError(
            f"import-control: systems(base) in {path} returned {type(got).__name__}, expected a dict "
            "with keys observer, bank, controller"
        )
    unknown = set(got) - {"observer", "bank", "controller", "pole_disk"}
    if unknown:
        raise ConfigError(
            f"import-control: {path} returned unknown keys {sorted(unknown)}; use observer, bank, "
            "controller, pole_disk"
        )
    src = {
        "file": str(path.resolve()),
        "file_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "entry": "systems(base)" if hasattr(mod, "systems") else "module variables",
    }
    opts = {"pole_disk": got.get("pole_disk"), **kwargs}
    return from_control(
        base,
        observer=got.get("observer"),
        bank=got.get("bank"),
        controller=got.get("controller"),
        source=src,
        **opts,
    )
