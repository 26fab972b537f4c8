"""Simulation scenarios: built-in named ones and TOML scenario files.

A scenario describes one Monte Carlo experiment: horizon and step, the evaluation window, initial state,
reference ``w(t)``, disturbance, optional sensor noise and saturation, and a list of fault *slots*.  Any
fault parameter may be random (drawn per realization); see ``docs/simulator.md``
for the TOML format, which is exactly the dictionary accepted by
:meth:`Scenario.from_dict` (the built-ins are written in it too).

Value forms of a fault field (``type``, ``sensor``, ``onset``, ``end``,
``magnitude``, ``frequency``, ``duty``)::

    onset = 45.0                              # fixed
    onset = { uniform = [20.0, 50.0] }        # uniform in [lo, hi]
    magnitude = { loguniform = [0.05, 2.0] }  # log-uniform in [lo, hi] (lo > 0)
    sensor = { choice = ["x", "y", "z", "psi"] }   # one of, equally likely
    sensor = "any"                            # any sensor of the design
    magnitude = { bias = { uniform = [0.2, 2.0] }, drift = 0.05 }  # by fault type

Sensors are given by name (``"y"``) or by 0-based index into the design's
sensor list (the paper's "sensor 2" is ``"y"``, index 1).

Random draws are reproducible and independent of chunking: realization ``r``
uses the key ``fold_in(fold_in(PRNGKey(seed), r), 2)``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..choices import FaultType, Reconfigure, StateFeedback
from ..design.model import N_STATES, STATE_NAMES
from ..errors import ConfigError
from ..io import read_config_text
from .blocks import TABLES
from .blocks.imu import estimator
from .blocks.wind import WindSpec
from .builtin_scenarios import (  # PAPER_*, RANDOM_MAGNITUDE: re-exported with the scenarios
    BUILTIN,
    PAPER_X0,
)
from .builtin_scenarios import PAPER_BIAS as PAPER_BIAS
from .builtin_scenarios import PAPER_REFERENCE as PAPER_REFERENCE
from .builtin_scenarios import PAPER_SINUSOID as PAPER_SINUSOID
from .builtin_scenarios import PAPER_XHAT0 as PAPER_XHAT0
from .builtin_scenarios import RANDOM_MAGNITUDE as RANDOM_MAGNITUDE
from .distributions import Dist, draw, number, parse_dist
from .faults import FAULT_CODE, FAULT_TYPES, FIELDS, STEP_SLACK, check_fault_arrays, target_index
from .rng import scenario_uniforms
from .scenario_parts import imu_table_to_obj, parse_disturbance, parse_imu_table
from .uncertainty import levels_to_obj, parse_plant, plant_to_obj

STATE_FEEDBACK = ("estimated", "true")
INPUT_ROTATION = ("measured", "estimated", "yaw_observer", "true")
ESTIMATE_INIT = ("fixed", "measured")
#: On-line reconfiguration (lpvjax.sim.blocks.supervisor): none, or to the GOS bank member without the isolated sensor.
RECONFIGURE = tuple(r.value for r in Reconfigure)
#: Where the scalar disturbance d enters: the sensors (D_d d, Eq. 33) and the dynamics (R d, Eq. 3), or one of them
#: (attribution studies).
DISTURBANCE_ON = ("both", "sensors", "dynamics")
#: Largest step (s) accepted: above it the closed loop is not integrated faithfully (docs/simulator.md,
#: "Step size": without disturbance, residual peaks +46 % at 0.04 s and +65 % at 0.05 s against 0.005 s;
#: flights diverge from 0.1 s).
MAX_DT = 0.04
#: Most steps of a flight (``horizon / dt``): the step index is a 32-bit integer in the simulator.
MAX_STEPS = 2**31 - 1
INTEGRATOR_INIT = ("bumpless", "zero")
_TOP_KEYS = {
    "name",
    "description",
    "horizon",
    "dt",
    "eval_start",
    "split_at",
    "state_feedback",
    "input_rotation",
    "estimate_init",
    "integrator_init",
    "reconfigure",
    "initial",
    "disturbance",
    "reference",
    "saturation",
    "faults",
    "plant",
    "imu",
}
_FAULT_DEFAULTS = {
    "type": "none",
    "sensor": -1,
    "onset": math.inf,
    "end": math.inf,
    "magnitude": 0.0,
    "frequency": 0.0,
    "duty": 0.5,
}
_INPUTS = ("u1", "u2", "u3", "u4")


# ----------------------------------------------------------------- scenario


@dataclasses.dataclass(frozen=True)
class FaultSpec:
    """One fault slot: a :class:`Dist` per field of :data:`lpvjax.sim.faults.FIELDS`."""

    dists: tuple[tuple[str, Dist], ...]

    def get(self, name: str) -> Dist:
        return dict(self.dists)[name]

    def to_obj(self) -> dict:
        return {k: d.to_obj() for k, d in self.dists}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One Monte Carlo experiment (see the module docstring and ``docs/simulator.md``).

    Attributes
    ----------
    name, description : str
    horizon, dt, eval_start : float
        Horizon ``T`` (s), step (s; must divide ``T``, at most :data:`MAX_DT`), start of the evaluation
        window (s).
    split_at : float
        Time (s) at which the evaluated flight is split into a "pre" window ``[eval_start, t_split)``
        and a "post" window ``[t_split, T]``, ``t_split = min(split_at, earliest fault onset)``;
        ``inf`` (default): split at the earliest onset only.  A fault-free flight with a finite
        ``split_at`` is scored over the same windows as a faulty flight with that onset (ROC negatives).
    state_feedback : {"estimated", "true"}
        Controller fed the main observer's estimate (default) or the true state.
    input_rotation : {"measured", "estimated", "yaw_observer", "true"}
        Yaw used by ``to_physical_input`` (the exact input rotation, paper-notes §15): the measured yaw
        (its sensor disturbance is rotated into the torques), the main observer's ``psi_hat = x_hat[3]``
        (every sensor fault reaches it through T2, paper-notes §20), the design's yaw-channel observer on
        the psi sensor alone (paper-notes §24), or the true yaw -- an idealized bound for attribution
        studies, not a loop anyone can build.
    estimate_init : {"fixed", "measured"}
        Initial estimate: ``xhat0`` as given (the paper's, paper-notes §21), or with its measured
        components (the sensors) taken from ``y(0)``, as a real system starts.
    integrator_init : {"bumpless", "zero"}
        ``eps(0) = -K2^-1 K1 x_fb(0)`` so that ``mu~(0) = 0`` (default, docs/interfaces.md), or 0.
    reconfigure : {"off", "bank", "accommodate", "replace"}
        On-line fault tolerance (:mod:`lpvjax.sim.blocks.supervisor`): at the first alarm the controller holds the
        model prediction, the directional rule isolates, then ``"bank"`` switches the feedback to the bank
        member without the isolated sensor, ``"accommodate"`` estimates that sensor's bias, subtracts it and
        restarts the observers, ``"replace"`` (IMU-driven residuals) replaces that sensor by its kinematic
        filter's IMU prediction.  Needs tuned thresholds and their onset statistics.
    x0, xhat0, x0_spread : tuple of 12 floats
        Physical initial state, observer initial estimate; each realization's
        ``x(0)`` is ``x0 + uniform(-x0_spread, x0_spread)`` (independently per component).
    reference : dict
        Tracked-output name -> ``((t0, v0), (t1, v1), ...)``: ``w(t) = v_j`` for
        ``t_j <= t < t_{j+1}``; a tracked output not listed holds its ``x0`` value.
    disturbance_on : {"both", "sensors", "dynamics"}
        Where ``d`` enters (TOML ``disturbance.on``): both (the paper), or only the sensors / the dynamics.
    amplitude, hold_steps : float, int
        ``d(t)`` uniform in ``[-amplitude, amplitude]`` held ``hold_steps`` steps.
    noise_std, walk_std : float or tuple of (sensor, float)
        Extra white Gaussian sensor noise and random-walk sensor error (per sqrt(s)), one level for every
        sensor or a level per named sensor (:mod:`lpvjax.sim.uncertainty`).
    gust_std, gust_tau : tuple of 3 floats, float
        Gauss-Markov wind-gust acceleration (m/s^2, per axis x, y, z) and its correlation time (s); off when
        every ``gust_std`` is 0.
    wind : WindSpec or None
        Dryden wind through rotor drag (:mod:`lpvjax.sim.blocks.wind`, docs/disturbances.md); ``None``: off.
    plant : tuple
        Per-realization plant parameters (:func:`lpvjax.sim.uncertainty.parse_plant`); empty: nominal.
    saturation : dict
        Input name (``u1``..``u4``) -> ``(lo, hi)`` bounds; empty: no saturation.
    faults : tuple of FaultSpec
    """

    name: str = "custom"
    description: str = ""
    horizon: float = 60.0
    dt: float = 0.01
    eval_start: float = 10.0
    split_at: float = math.inf
    state_feedback: str = "estimated"
    input_rotation: str = "yaw_observer"
    estimate_init: str = "measured"
    integrator_init: str = "bumpless"
    reconfigure: str = Reconfigure.OFF
    x0: tuple[float, ...] = PAPER_X0
    xhat0: tuple[float, ...] = PAPER_XHAT0
    x0_spread: tuple[float, ...] = (0.0,) * N_STATES
    reference: tuple[tuple[str, tuple[tuple[float, float], ...]], ...] = ()
    amplitude: float = 0.5
    disturbance_on: str = "both"
    hold_steps: int = 1
    noise_std: float | tuple[tuple[str, float], ...] = 0.0
    saturation: tuple[tuple[str, tuple[float, float]], ...] = ()
    faults: tuple[FaultSpec, ...] = ()
    walk_std: float | tuple[tuple[str, float], ...] = 0.0
    gust_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_tau: float = 1.0
    wind: WindSpec | None = None  # Dryden turbulence + mean wind through rotor drag (lpvjax.sim.blocks.wind)
    plant: tuple = ()
    thrust_decay: float = 0.0  # 1/s, battery sag (lpvjax.sim.blocks.plant)
    mass_step: tuple[float, float] | None = (
        None  # (time s, relative change), payload (lpvjax.sim.blocks.plant)
    )
    imu: tuple | None = None  # [imu] table of a design with residuals "imu" (lpvjax.sim.scenario_parts)
    tables: tuple = ()  # (TABLE, parsed items) of the blocks' own tables present (lpvjax.sim.blocks.TABLES)

    # -------------------------------------------------------------- building
    @classmethod
    def from_dict(cls, d: Mapping[str, Any], name: str | None = None) -> Scenario:
        """Build and validate a scenario from the TOML dictionary layout."""
        d = dict(d)
        unknown = set(d) - _TOP_KEYS - set(TABLES)
        if unknown:
            allowed = sorted(_TOP_KEYS | set(TABLES))
            raise ConfigError(f"scenario: unknown keys {sorted(unknown)}; allowed: {allowed}")
        kw: dict[str, Any] = {
            "name": str(name or d.get("name", "custom")),
            "description": str(d.get("description", "")),
        }
        for key in ("horizon", "dt", "eval_start", "split_at"):
            if key in d:
                kw[key] = number(d[key], f"scenario.{key}")
        for key in ("state_feedback", "input_rotation", "integrator_init", "estimate_init", "reconfigure"):
            if key in d:
                kw[key] = d[key]
        init = dict(d.get("initial", {}))
        bad = set(init) - {"x0", "xhat0", "x0_spread"}
        if bad:
            raise ConfigError(f"scenario.initial: unknown keys {sorted(bad)}; allowed x0, xhat0, x0_spread")
        for key in ("x0", "xhat0", "x0_spread"):
            if key in init:
                kw[key] = _vec12(init[key], f"scenario.initial.{key}")
        kw.update(parse_disturbance(d.get("disturbance", {})))
        if "plant" in d:
            kw["plant"] = parse_plant(d["plant"])
        if "imu" in d:
            kw["imu"] = parse_imu_table(d["imu"])
        ref = d.get("reference", {})
        if not isinstance(ref, Mapping):
            raise ConfigError("scenario.reference must be a table: name = [[t, value], ...] or name = value")
        kw["reference"] = tuple((str(k), _steps(v, f"scenario.reference.{k}")) for k, v in ref.items())
        sat = d.get("saturation", {})
        if not isinstance(sat, Mapping):
            raise ConfigError("scenario.saturation must be a table: u1 = [lo, hi], ...")
        sat_t = []
        for k, v in sat.items():
            if k not in _INPUTS:
                raise ConfigError(
                    f"scenario.saturation: unknown input {k!r}; choose from {', '.join(_INPUTS)}"
                )
            if not (isinstance(v, Sequence) and len(v) == 2):
                raise ConfigError(f"scenario.saturation.{k} must be [lo, hi], got {v!r}")
            lo, hi = number(v[0], f"scenario.saturation.{k}[0]"), number(v[1], f"scenario.saturation.{k}[1]")
            if not lo < hi:
                raise ConfigError(f"scenario.saturation.{k} needs lo < hi, got [{lo}, {hi}]")
            sat_t.append((k, (lo, hi)))
        kw["saturation"] = tuple(sat_t)
        faults = d.get("faults", [])
        if not isinstance(faults, Sequence) or isinstance(faults, (str, bytes)):
            raise ConfigError("scenario.faults must be an array of tables ([[faults]] in TOML)")
        specs = []
        for i, f in enumerate(faults):
            field = f"scenario.faults[{i}]"
            if not isinstance(f, Mapping):
                raise ConfigError(f"{field} must be a table")
            bad = set(f) - set(FIELDS)
            if bad:
                raise ConfigError(f"{field}: unknown keys {sorted(bad)}; allowed {', '.join(FIELDS)}")
            if "type" not in f:
                raise ConfigError(f"{field}.type is missing; choose from {', '.join(FAULT_TYPES)}")
            if f.get("type") != FaultType.NONE and "sensor" not in f:
                raise ConfigError(f"{field}.sensor is missing (a name like 'y' or a 0-based index)")
            if f.get("type") != FaultType.NONE and "onset" not in f:
                raise ConfigError(f"{field}.onset is missing (s)")
            specs.append(
                FaultSpec(
                    tuple((k, parse_dist(f.get(k, _FAULT_DEFAULTS[k]), f"{field}.{k}", k)) for k in FIELDS)
                )
            )
        kw["faults"] = tuple(specs)
        kw["tables"] = tuple((name, b.parse_table(d[name])) for name, b in TABLES.items() if name in d)
        return cls(**kw).validated()

    def to_dict(self) -> dict[str, Any]:
        """The TOML dictionary layout (round-trips through :meth:`from_dict`)."""
        return {
            "name": self.name,
            "description": self.description,
            "horizon": self.horizon,
            "dt": self.dt,
            "eval_start": self.eval_start,
            "split_at": self.split_at,
            "state_feedback": self.state_feedback,
            "input_rotation": self.input_rotation,
            "integrator_init": self.integrator_init,
            "estimate_init": self.estimate_init,
            "reconfigure": self.reconfigure,
            "initial": {"x0": list(self.x0), "xhat0": list(self.xhat0), "x0_spread": list(self.x0_spread)},
            "disturbance": {
                "amplitude": self.amplitude,
                "on": self.disturbance_on,
                "hold_steps": self.hold_steps,
                "noise_std": levels_to_obj(self.noise_std),
                # the models beyond the paper's, only when used (a configuration records what it uses)
                **({"walk_std": levels_to_obj(self.walk_std)} if self.walk_std else {}),
                **({"gust": {"std": list(self.gust_std), "tau": self.gust_tau}} if self.gusty else {}),
                **({"wind": self.wind.to_obj()} if self.wind is not None else {}),
                **({"thrust_decay": self.thrust_decay} if self.thrust_decay else {}),
                **(
                    {"mass_step": {"time": self.mass_step[0], "delta": self.mass_step[1]}}
                    if self.mass_step is not None
                    else {}
                ),
            },
            "reference": {k: [list(s) for s in v] for k, v in self.reference},
            "saturation": {k: list(v) for k, v in self.saturation},
            "faults": [f.to_obj() for f in self.faults],
            **({"plant": plant_to_obj(self.plant)} if self.plant else {}),
            **({"imu": imu_table_to_obj(self.imu)} if self.imu is not None else {}),
            **{name: dict(items) for name, items in self.tables},
        }

    @property
    def noisy(self) -> bool:
        """White sensor noise on (some level > 0)."""
        return _any_level(self.noise_std)

    @property
    def walking(self) -> bool:
        """Random-walk sensor error on (some level > 0)."""
        return _any_level(self.walk_std)

    @property
    def gusty(self) -> bool:
        """Wind gust on (some axis' std > 0)."""
        return any(v > 0 for v in self.gust_std)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (e.g. ``horizon``, ``dt``), validated."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None}).validated()

    def validated(self) -> Scenario:
        """Check the design-independent fields; return ``self``.

        Raises
        ------
        ConfigError
            Naming the field.
        """
        for key in ("horizon", "dt"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"scenario.{key} (--{key}) must be a finite number > 0, got {v!r}")
        if self.dt > MAX_DT:
            raise ConfigError(
                f"scenario.dt (--dt) = {self.dt:g} s is above {MAX_DT:g} s, where the closed loop is no "
                "longer integrated faithfully (docs/simulator.md, 'Step size'); use a smaller step, "
                "e.g. 0.01 s (the default)"
            )
        n = self.horizon / self.dt
        if not n < MAX_STEPS:  # inf included
            raise ConfigError(
                f"scenario.horizon / dt = {self.horizon:g} s / {self.dt:g} s is {n:.3g} steps, above the "
                f"{MAX_STEPS} a flight can have (its step index is a 32-bit integer); give a shorter horizon"
            )
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ConfigError(f"scenario.dt = {self.dt:g} s does not divide the horizon {self.horizon:g} s")
        if not (0 <= self.eval_start < self.horizon):
            raise ConfigError(
                f"scenario.eval_start (--eval-start) must be in [0, horizon = {self.horizon:g}) s, got "
                f"{self.eval_start:g}"
            )
        if not (self.split_at == math.inf or self.eval_start <= self.split_at < self.horizon):
            raise ConfigError(
                f"scenario.split_at must be in [eval_start = {self.eval_start:g}, horizon = "
                f"{self.horizon:g}) s or inf, got {self.split_at:g}"
            )
        if self.state_feedback not in STATE_FEEDBACK:
            raise ConfigError(
                f"scenario.state_feedback must be one of {STATE_FEEDBACK}, got {self.state_feedback!r}"
            )
        if self.input_rotation not in INPUT_ROTATION:
            raise ConfigError(
                f"scenario.input_rotation must be one of {INPUT_ROTATION}, got {self.input_rotation!r}"
            )
        if self.estimate_init not in ESTIMATE_INIT:
            raise ConfigError(
                f"scenario.estimate_init must be one of {ESTIMATE_INIT}, got {self.estimate_init!r}"
            )
        if self.integrator_init not in INTEGRATOR_INIT:
            raise ConfigError(
                f"scenario.integrator_init must be one of {INTEGRATOR_INIT}, got {self.integrator_init!r}"
            )
        if self.reconfigure not in RECONFIGURE:
            raise ConfigError(f"scenario.reconfigure must be one of {RECONFIGURE}, got {self.reconfigure!r}")
        if self.reconfigure != Reconfigure.OFF and self.state_feedback == StateFeedback.TRUE:
            raise ConfigError(
                f"scenario.reconfigure = {self.reconfigure!r} reconfigures the estimate feedback; it "
                "needs state_feedback = 'estimated'"
            )
        if self.disturbance_on not in DISTURBANCE_ON:
            raise ConfigError(
                f"scenario.disturbance.on must be one of {DISTURBANCE_ON}, got {self.disturbance_on!r}"
            )
        if not (math.isfinite(self.amplitude) and self.amplitude >= 0):
            raise ConfigError(f"scenario.disturbance.amplitude must be >= 0, got {self.amplitude!r}")
        for key in ("noise_std", "walk_std"):
            v = getattr(self, key)
            vals = [x for _, x in v] if isinstance(v, tuple) else [v]
            if not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in vals):
                raise ConfigError(f"scenario.disturbance.{key} must be >= 0, got {v!r}")
        if isinstance(self.hold_steps, bool) or not isinstance(self.hold_steps, int) or self.hold_steps < 1:
            raise ConfigError(
                f"scenario.disturbance.hold_steps must be an integer >= 1, got {self.hold_steps!r}"
            )
        if any(s < 0 for s in self.x0_spread):
            raise ConfigError("scenario.initial.x0_spread must be >= 0")
        if self.mass_step is not None and math.ceil(self.mass_step[0] / self.dt - STEP_SLACK) >= self.n_steps:
            # the mass step (lpvjax.sim.blocks.plant: its first sample k >= time / dt) would never come: a no-op
            raise ConfigError(
                f"scenario.disturbance.mass_step.time = {self.mass_step[0]:g} s is not before the end of the "
                f"flight (horizon {self.horizon:g} s), so the mass never changes: give a time below the "
                "horizon, or drop mass_step"
            )
        names = [k for k, _ in self.reference]
        if len(set(names)) != len(names):
            raise ConfigError(f"scenario.reference has duplicates: {names}")
        return self

    # -------------------------------------------------------------- design-dependent parts
    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.dt))

    def reference_table(self, tracked: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Step times ``(S,)`` and values ``(S, t)`` of ``w(t)`` for the design's tracked outputs.

        Raises
        ------
        ConfigError
            A reference names an output that the design does not track.
        """
        ref = dict(self.reference)
        for k in ref:
            if k not in tracked:
                raise ConfigError(
                    f"scenario.reference.{k}: the design does not track {k!r} (tracked: {', '.join(tracked)})"
                )
        times = sorted({0.0} | {s[0] for v in ref.values() for s in v})
        vals = np.zeros((len(times), len(tracked)))
        for j, name in enumerate(tracked):
            steps = ref.get(name, ((0.0, self.x0[STATE_NAMES.index(name)]),))
            for i, t in enumerate(times):
                cur = steps[0][1] if t < steps[0][0] else None
                for ts, v in steps:
                    if ts <= t:
                        cur = v
                vals[i, j] = cur
        return np.asarray(times), vals

    def reference_at(self, t: np.ndarray, tracked: Sequence[str]) -> np.ndarray:
        """``w(t)`` at times ``t`` (shape ``(len(t), n_tracked)``)."""
        times, vals = self.reference_table(tracked)
        idx = np.searchsorted(times, np.asarray(t) + 1e-9 * self.dt, side="right") - 1
        return vals[np.clip(idx, 0, len(times) - 1)]

    def step_fields(self) -> dict[str, Any]:
        """The fields of :class:`~lpvjax.sim.prepare.StepConfig` the scenario fixes (its static switches)."""
        sat = self.saturation_bounds()
        return {
            "dt": float(self.dt),
            "n_steps": self.n_steps,
            "hold": self.hold_steps,
            "noise": self.noisy,
            "walk": self.walking,
            "gust": self.gusty,
            "wind": self.wind is not None,
            "state_feedback": self.state_feedback,
            "input_rotation": self.input_rotation,
            "integrator_init": self.integrator_init,
            "estimate_init": self.estimate_init,
            "saturation": None if sat is None else (tuple(sat[0].tolist()), tuple(sat[1].tolist())),
            "n_faults": len(self.faults),
            "reconfigure": self.reconfigure,
            "events": bool(self.thrust_decay) or self.mass_step is not None,
            "tables": tuple(name for name, _ in self.tables),
            "attitude": estimator(None if self.imu is None else dict(self.imu)),
        }

    def table(self, name: str) -> dict[str, Any] | None:
        """A block's table ``[name]`` as parsed by the block (``None``: absent, the block is off)."""
        return next((dict(items) for key, items in self.tables if key == name), None)

    def saturation_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(lo, hi)`` arrays of the four physical inputs, or ``None`` when saturation is off."""
        if not self.saturation:
            return None
        lo, hi = np.full(4, -np.inf), np.full(4, np.inf)
        for k, (a, b) in self.saturation:
            lo[_INPUTS.index(k)], hi[_INPUTS.index(k)] = a, b
        return lo, hi

    def realize(
        self, sensors: Sequence[str], start: int, n: int, seed: int, targets: Sequence[str] | None = None
    ) -> dict[str, np.ndarray]:
        """Draw the fault slots and initial states of realizations ``start .. start + n - 1``.

        Returns a dict with arrays ``type, sensor, onset, end, magnitude, frequency,
        duty`` of shape ``(n, F)`` and ``x0`` of shape ``(n, 12)``, validated
        against the design's ``sensors`` and fault ``targets`` (:func:`lpvjax.sim.faults.fault_targets`; default:
        the sensors).  ``sensor = "any"`` draws among the sensors.

        Raises
        ------
        ConfigError
            A sensor that does not exist, an onset outside ``[eval_start, horizon)``, ...
        """
        F = len(self.faults)
        u = scenario_uniforms(seed, start, n, F * len(FIELDS) + N_STATES)  # (n, F*7 + 12)
        out: dict[str, list[np.ndarray]] = {}
        p = len(sensors)
        targets = list(sensors) if targets is None else list(targets)
        for i, spec in enumerate(self.faults):
            field = f"scenario {self.name}: faults[{i}]"
            cols = {}
            for j, fname in enumerate(FIELDS):
                uj = u[:, i * len(FIELDS) + j]
                dist = spec.get(fname)
                if fname == "type":
                    cols[fname] = np.array([FAULT_CODE[v] for v in draw(dist, uj, None, field + ".type")])
                elif fname == "sensor":
                    if dist.kind == "any":
                        dist = Dist("choice", tuple(range(p)))
                    vals = draw(dist, uj, None, field + ".sensor")
                    # an empty ("none") slot keeps sensor -1
                    cols[fname] = np.array(
                        [
                            -1
                            if (t == FAULT_CODE["none"] and v == -1)
                            else target_index(v, targets, field + ".sensor")
                            for t, v in zip(cols["type"], vals)
                        ]
                    )
                else:
                    cols[fname] = np.asarray(
                        draw(dist, uj, cols["type"], f"{field}.{fname}", default=_FAULT_DEFAULTS[fname]),
                        float,
                    )
            for fname in FIELDS:
                out.setdefault(fname, []).append(cols[fname])
        res = (
            {k: (np.stack(v, axis=1) if v else np.zeros((n, 0))) for k, v in out.items()}
            if F
            else {k: np.zeros((n, 0), dtype=np.int64 if k in ("type", "sensor") else float) for k in FIELDS}
        )
        res["type"] = res["type"].astype(np.int32)
        res["sensor"] = res["sensor"].astype(np.int32)
        check_fault_arrays(
            res, len(targets), self.horizon, self.eval_start, field=f"scenario {self.name}: faults"
        )
        spread = np.asarray(self.x0_spread)
        ux = u[:, F * len(FIELDS) :]
        res["x0"] = np.asarray(self.x0)[None, :] + spread[None, :] * (2.0 * ux - 1.0)
        return res


def _any_level(v: float | tuple) -> bool:
    return any(x > 0 for _, x in v) if isinstance(v, tuple) else v > 0


def _vec12(v: Any, field: str) -> tuple[float, ...]:
    if not (isinstance(v, Sequence) and len(v) == N_STATES):
        raise ConfigError(
            f"{field} must be a list of {N_STATES} numbers (state order {', '.join(STATE_NAMES)})"
        )
    out = tuple(number(a, f"{field}[{i}]") for i, a in enumerate(v))
    if not all(math.isfinite(a) for a in out):
        raise ConfigError(f"{field} must be finite")
    return out


def _steps(v: Any, field: str) -> tuple[tuple[float, float], ...]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return ((0.0, float(v)),)
    if not (isinstance(v, Sequence) and len(v) > 0):
        raise ConfigError(f"{field} must be a number or a list of [time, value] pairs")
    out = []
    for i, s in enumerate(v):
        if not (isinstance(s, Sequence) and len(s) == 2):
            raise ConfigError(f"{field}[{i}] must be [time, value], got {s!r}")
        t, val = number(s[0], f"{field}[{i}][0]"), number(s[1], f"{field}[{i}][1]")
        if not (math.isfinite(t) and t >= 0 and math.isfinite(val)):
            raise ConfigError(f"{field}[{i}] must be finite with time >= 0, got {list(s)}")
        out.append((t, val))
    ts = [t for t, _ in out]
    if ts != sorted(ts) or len(set(ts)) != len(ts):
        raise ConfigError(f"{field}: step times must be strictly increasing, got {ts}")
    return tuple(out)


def builtin_names() -> list[str]:
    return sorted(BUILTIN)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML scenario file.

    Raises
    ------
    ConfigError
        Unknown name, unreadable file or invalid contents (naming the field).
    """
    s = str(name_or_path)
    if s in BUILTIN:
        return Scenario.from_dict(copy.deepcopy(BUILTIN[s]), name=s)
    path = Path(s)
    if path.suffix == ".toml" or path.exists():
        try:
            data = tomllib.loads(read_config_text(path, "scenario file"))
        except FileNotFoundError:
            raise ConfigError(f"scenario file {path} not found") from None
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"scenario file {path}: {' '.join(str(exc).split())}") from None
        return Scenario.from_dict(data, name=data.get("name", path.stem))
    raise ConfigError(f"unknown scenario {s!r}: give a TOML file or one of {', '.join(builtin_names())}")
