"""The design pipeline and the design file (the interface between synthesis and simulation).

``synthesize(DesignConfig())`` builds the LPV model, synthesizes the main
observer, the GOS bank and its incidence matrix and the tracking
controller, then runs the independent certificates.  ``Design.save(dir)``
writes ``design.npz`` (arrays) and ``design.json`` (metadata) atomically;
``load_design(dir)`` reads them back.  The layout is documented in
``docs/design.md`` and ``docs/interfaces.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import ConfigError, DesignFileError
from .io import atomic_savez, atomic_write_json, file_sha256, versions
from .model import QuadrotorParams

LAYOUT_VERSION = 1


@dataclasses.dataclass(frozen=True)
class DesignConfig:
    """Every choice that shapes a design (defaults: the paper's, see docs/design.md).

    Attributes
    ----------
    coordinates : {"heading", "paper"}
        ``"heading"`` (default): exact yaw rotation of states and inputs
        (ERRATA 15a); ``"paper"``: the literal formulation (infeasible on the
        paper's vertices, ERRATA 14).
    psi_vertices : sequence of float
        Yaw vertices (paper: -1.8, 1.8, 0).
    sigma : float
        Width of the Gaussian scheduling functions (Eq. 47).
    sensors, tracked : sequence of str
        Measured states (C) and tracked outputs (x, y, z, psi).
    dd : dict
        Disturbance-to-sensor gains (D_d); default Section 4's.
    disk : (centre, radius)
        Observer pole disk (paper D(0.5, 0.5): centre -0.5, radius 0.5).
    decay : float
        Observer decay margin beta (Remark 1 guard).
    weighting : {"projector", "identity"}
        Residual weighting W.
    alpha : float
        Controller alpha-stability (Corollary 2, paper 1.5).
    ctrl_radius : float
        Controller speed bound (poles inside |lambda| < ctrl_radius).
    solver : {"clarabel", "scs"}
        Solver tried first (the other is the fallback).
    """

    coordinates: str = "heading"
    psi_vertices: tuple[float, ...] = (-1.8, 1.8, 0.0)
    sigma: float = 0.8
    sensors: tuple[str, ...] = ("x", "y", "z", "psi")
    tracked: tuple[str, ...] = ("x", "y", "z", "psi")
    dd: dict | None = None
    disk: tuple[float, float] = (-0.5, 0.5)
    decay: float = 0.2
    weighting: str = "projector"
    alpha: float = 1.5
    ctrl_radius: float = 10.0
    solver: str = "clarabel"
    params: QuadrotorParams = QuadrotorParams()

    def __post_init__(self) -> None:
        def num(name, v):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{name} must be a finite number, got {v!r}")
            return float(v)

        if len(self.disk) != 2:
            raise ConfigError(f"disk must be (centre, radius), got {self.disk!r}")
        c, r = num("disk centre", self.disk[0]), num("disk radius", self.disk[1])
        if r <= 0:
            raise ConfigError(f"disk radius must be > 0, got {r}")
        if c + r > 0:
            raise ConfigError(f"disk (centre {c}, radius {r}) is not in the left half-plane: "
                              "need centre + radius <= 0")
        decay = num("decay", self.decay)
        if decay < 0:
            raise ConfigError(f"decay must be >= 0, got {decay}")
        if decay >= -(c - r):
            raise ConfigError(f"decay margin {decay} excludes the whole disk (its leftmost point is {c - r})")
        alpha = num("alpha", self.alpha)
        if alpha < 0:
            raise ConfigError(f"alpha must be >= 0 (alpha-stability margin), got {alpha}")
        if num("ctrl_radius", self.ctrl_radius) <= alpha:
            raise ConfigError(f"ctrl_radius ({self.ctrl_radius}) must exceed alpha ({alpha})")
        if self.solver not in ("clarabel", "scs"):
            raise ConfigError(f"solver must be 'clarabel' or 'scs', got {self.solver!r}")
        if self.weighting not in ("projector", "identity"):
            raise ConfigError(f"weighting must be 'projector' or 'identity', got {self.weighting!r}")
        num("sigma", self.sigma)

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["params"] = self.params.as_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DesignConfig":
        d = dict(d)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"design config: unknown keys {sorted(unknown)}")
        if "params" in d and isinstance(d["params"], dict):
            d["params"] = QuadrotorParams(**d["params"])
        for k in ("psi_vertices", "sensors", "tracked", "disk"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)


@dataclasses.dataclass
class Design:
    """A frozen design: arrays (``design.npz``) and metadata (``design.json``)."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]
    path: Path | None = None

    @property
    def hash(self) -> str:
        if self.path is not None and (self.path / "design.npz").exists():
            return file_sha256(self.path / "design.npz")
        import hashlib

        h = hashlib.sha256()
        for k in sorted(self.arrays):
            h.update(k.encode())
            h.update(np.ascontiguousarray(self.arrays[k]).tobytes())
        return h.hexdigest()

    @property
    def sensors(self) -> list[str]:
        return list(self.meta["config"]["sensors"])

    @property
    def tracked(self) -> list[str]:
        return list(self.meta["config"]["tracked"])

    @property
    def coordinates(self) -> str:
        return self.meta["config"]["coordinates"]

    @property
    def params(self) -> QuadrotorParams:
        return QuadrotorParams(**self.meta["config"]["params"])

    @property
    def n_sensors(self) -> int:
        return int(self.arrays["C"].shape[0])

    def save(self, out: str | Path) -> Path:
        """Write ``out/design.npz`` and ``out/design.json`` atomically."""
        out = Path(out)
        atomic_savez(out / "design.npz", **self.arrays)
        self.path = out
        meta = dict(self.meta)
        meta["design_hash"] = file_sha256(out / "design.npz")
        atomic_write_json(out / "design.json", meta)
        self.meta = meta
        return out


def load_design(path: str | Path) -> Design:
    """Load a design folder (or its ``design.npz``).

    Raises
    ------
    DesignFileError
        Missing files, unreadable files or an incompatible layout version.
    """
    path = Path(path)
    if path.is_file():
        path = path.parent
    npz, js = path / "design.npz", path / "design.json"
    for f in (npz, js):
        if not f.exists():
            raise DesignFileError(f"design file {f} not found; run 'lpvjax design --out {path}' first")
    try:
        meta = json.loads(js.read_text())
        with np.load(npz, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise DesignFileError(f"cannot read design in {path}: {' '.join(str(exc).split())}") from None
    lv = meta.get("layout_version")
    if lv != LAYOUT_VERSION:
        raise DesignFileError(f"design in {path} has layout_version {lv!r}, this lpvjax (layout {LAYOUT_VERSION}) "
                              "cannot read it; re-run 'lpvjax design'")
    required = ["psi_vertices", "observer_N", "controller_K", "incidence", "C", "u_eq"]
    missing = [k for k in required if k not in arrays]
    if missing:
        raise DesignFileError(f"design in {path} lacks arrays {missing}; re-run 'lpvjax design'")
    return Design(arrays=arrays, meta=meta, path=path)


def synthesize(config: DesignConfig = DesignConfig(), verify: bool = True, log=None) -> Design:
    """Run the whole offline design.

    Parameters
    ----------
    config : DesignConfig
    verify : bool
        Run the certificates and raise :class:`CertificateError` on failure.
    log : callable, optional
        Called with progress lines (e.g. ``print``).

    Raises
    ------
    ConfigError, SynthesisError, CertificateError
    """
    from .bank import incidence_matrix, isolability, synthesize_bank
    from .certificates import verify_arrays
    from .controller import synthesize_controller
    from .lpv import build_lpv
    from .observer import is_observable, synthesize_observer, weighting

    say = log or (lambda s: None)
    t0 = time.perf_counter()
    model = build_lpv(config.psi_vertices, config.sensors, config.tracked, config.coordinates, config.sigma,
                      config.dd, config.params)
    for i in range(model.h):
        if not is_observable(model.A[i], model.C):
            raise ConfigError(f"sensors {list(config.sensors)} leave the system unobservable at vertex "
                              f"psi={model.psi_vertices[i]:g}; add sensors (positions and yaw are integrators)")
    W = weighting(model.Dd, config.weighting)
    obs = synthesize_observer(model.A, model.B, model.R, model.C, model.Dd, W, disk=config.disk,
                              decay=config.decay, name="observer", solver=config.solver)
    say(f"observer: gamma = {obs.gamma:.6g}  ({obs.info.solver}, {obs.info.seconds:.2f} s)")
    bank = synthesize_bank(model, config.disk, config.decay, config.weighting, config.solver, model.sensors)
    for mem in bank:
        say(f"bank member without {model.sensors[mem.excluded]!r}: dim {mem.dim}, gamma = {mem.gains.gamma:.6g}  "
            f"({mem.gains.info.solver}, {mem.gains.info.seconds:.2f} s)")
    inc = incidence_matrix(bank)
    iso = isolability(inc)
    # Tracked outputs that are sensors carry D_d d into eps' = w - y (Eq. 8)
    Dt = np.array([model.Dd[list(model.sensors).index(s)] if s in model.sensors else np.zeros(model.Dd.shape[1])
                   for s in model.tracked])
    ctrl = synthesize_controller(model.A, model.B, model.R, model.Ct, Dt, alpha=config.alpha,
                                 radius=config.ctrl_radius, solver=config.solver)
    say(f"controller: gamma_c = {ctrl.gamma_c:.6g}, max |K| = {ctrl.max_gain:.4g}  "
        f"({ctrl.info.solver}, {ctrl.info.seconds:.2f} s)")
    arrays: dict[str, np.ndarray] = {
        "psi_vertices": model.psi_vertices, "sigma": np.array(model.sigma),
        "A": model.A, "B": model.B, "R": model.R, "C": model.C, "Dd": model.Dd, "Ct": model.Ct, "Dt": Dt,
        "sensor_idx": model.sensor_idx, "tracked_idx": model.tracked_idx, "u_eq": model.u_eq,
        "disk": np.array(config.disk, float),
        "observer_N": obs.N, "observer_G": obs.G, "observer_L": obs.L, "observer_K": obs.K,
        "observer_T1": obs.T1, "observer_T2": obs.T2, "observer_W": obs.W, "observer_Bd": obs.Bd,
        "observer_Cr": obs.Cr, "observer_Dr": obs.Dr, "observer_gamma": np.array(obs.gamma), "observer_P": obs.P,
        "incidence": inc,
        "controller_K": ctrl.K, "controller_Acl": ctrl.Acl, "controller_alpha": np.array(ctrl.alpha),
        "controller_X": ctrl.X, "controller_gamma": np.array(ctrl.gamma_c),
    }
    for mem in bank:
        k, g = mem.excluded, mem.gains
        arrays.update({
            f"bank{k}_N": g.N, f"bank{k}_G": g.G, f"bank{k}_L": g.L, f"bank{k}_K": g.K, f"bank{k}_T2": g.T2,
            f"bank{k}_W": g.W, f"bank{k}_C": mem.C, f"bank{k}_Q": mem.Q, f"bank{k}_sensors": mem.sensors,
            f"bank{k}_Bd": g.Bd, f"bank{k}_Cr": g.Cr, f"bank{k}_Dr": g.Dr, f"bank{k}_gamma": np.array(g.gamma),
            f"bank{k}_P": g.P,
        })
    solves = [obs.info.as_dict()] + [m.gains.info.as_dict() for m in bank] + [ctrl.info.as_dict()]
    meta: dict[str, Any] = {
        "layout_version": LAYOUT_VERSION,
        "config": config.as_dict(),
        "coordinates": config.coordinates,
        "psi_vertices": model.psi_vertices.tolist(),
        "sensors": list(model.sensors),
        "tracked": list(model.tracked),
        "gamma": obs.gamma,
        "gamma_c": ctrl.gamma_c,
        "controller_max_gain": ctrl.max_gain,
        "controller_cond_X": float(np.linalg.cond(ctrl.X)),
        # ERRATA 10: the DC gain of [d; w] -> x_c bounds gamma_c from below (>= 1 by tracking)
        "gamma_c_dc_lower_bound": float(np.linalg.norm(np.linalg.solve(
            ctrl.Acl[0, 0], np.hstack([np.vstack([model.R[0], -Dt]),
                                       np.vstack([np.zeros((model.n, len(model.tracked))),
                                                  np.eye(len(model.tracked))])])), 2)),
        "feedthrough_bound": float(np.linalg.svd(obs.Dr, compute_uv=False)[0]),
        "bank": [{"excluded": model.sensors[m.excluded], "dim": m.dim, "gamma": m.gains.gamma} for m in bank],
        "incidence": inc.tolist(),
        "isolability": {k: [model.sensors[i] for i in v] for k, v in iso.items()},
        "observer_eigs": {"max_real": float(np.linalg.eigvals(obs.N[0]).real.max()),
                          "min_real": float(np.linalg.eigvals(obs.N[0]).real.min())},
        "solves": solves,
        "solve_seconds": float(sum(s["seconds"] for s in solves)),
        "versions": versions(),
    }
    design = Design(arrays=arrays, meta=meta)
    if verify:
        rep = verify_arrays(arrays)
        meta["certificates"] = rep.as_list()
        meta["certificates_ok"] = rep.ok
        # actual H-infinity norms (frequency sweep) next to the LMI bounds gamma
        meta["hinf_sweep"] = {c.name[:-5]: c.value for c in rep.checks if c.name.endswith("_hinf")}
        rep.raise_if_failed()
    meta["wall_seconds"] = time.perf_counter() - t0
    return design


def parse_floats(text: str | Sequence[float], field: str) -> tuple[float, ...]:
    """Parse ``"-1.8,1.8,0"`` (CLI lists) with an error naming the option."""
    if not isinstance(text, str):
        return tuple(float(v) for v in text)
    items = [s for s in text.replace(" ", "").split(",") if s != ""]
    try:
        return tuple(float(s) for s in items)
    except ValueError:
        raise ConfigError(f"{field}: expected comma-separated numbers, got {text!r}") from None
