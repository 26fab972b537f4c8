"""The run driver: plan a run once, simulate it chunk by chunk (resumable), hand the chunks to a result sink.

:func:`simulate` is the entry point of the simulation layer.  A :class:`Plan` holds everything a chunk needs
(static config, prepared design, initial estimate, threshold grid, reference); each chunk of realizations is
padded to the plan's chunk size, so every chunk reuses one compiled function
(:class:`~lpvjax.sim.cache.CompileCache`).  :func:`drive` is the one chunk loop: the chunk store (with
``chunk_dir`` every finished chunk is written atomically and reused on a re-run; chunks of another
configuration are refused), progress, compile notices, timings; a :class:`Sink` makes the result:
:class:`MemorySink` (one :class:`SimResult`, :func:`simulate`), :class:`lpvjax.sim.stream.FolderSink` (a result
folder written chunk by chunk) and :class:`lpvjax.sim.multi.DetectorSink` (one result per detector of a pass).
:func:`run_meta` records every run alike, the start-up warning included.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import jax
import numpy as np

from ..choices import Detector, Dtype, InputRotation, IntegratorInit, Reconfigure, Residuals
from ..design.directions import fault_directions
from ..design.lpv import from_design_state, to_design_state
from ..errors import ConfigError
from ..io import atomic_savez, config_hash, versions
from ..progress import Progress, ambient
from ..runtime import resolve_devices
from .assemble import assemble
from .blocks import TRACES, select
from .blocks.detector import check_calibration
from .blocks.glr import tables as glr_tables
from .blocks.kinematic import kinematic_design, kinematic_timing
from .blocks.plant import PlantParams
from .blocks.wind import wind_params
from .cache import COMPILE_CACHE, CompileCache
from .chunks import open_store, read_chunk
from .faults import fault_targets, onset_step, to_params
from .grid import threshold_grid
from .options import SimOptions
from .plan import CHUNK_LAYOUT, ROW_BLOCK, Plan, cfar_steps, glr_steps
from .prepare import (
    StepConfig,
    as_design,
    design_hash,
    design_residuals,
    prepare_design,
)
from .results import SimResult
from .rng import DISTURBANCE, GUST, IMU, NOISE, TILT, TURBULENCE, WALK, realization_keys
from .scenarios import Scenario, load_scenario
from .startup import startup_counts, startup_message
from .step import STATUS, Init, RealInputs
from .uncertainty import draw_plant, sensor_levels

__all__ = [
    "Plan",
    "make_plan",
    "resolve_devices",
    "realization_inputs",
    "run_chunk",
    "assemble",
    "simulate_traces",
    "simulate",
    "run_config_hash",
    "pad_batch",
    "drive",
    "Run",
    "Sink",
    "MemorySink",
    "Tally",
    "ChunkCounts",
    "run_meta",
    "run_reporting",
    "CHUNK_LAYOUT",
    "ROW_BLOCK",
]


def make_plan(
    design,
    scenario: Scenario | str,
    options: SimOptions,
    thresholds: Any = None,
    cache: CompileCache | None = None,
    onset_noise: Any = None,
    calibration: Any = None,
) -> Plan:
    """Validate the inputs and prepare the compiled-shape configuration of a run.

    ``onset_noise = (mean, std)``: the fault-free onset statistics of tuned thresholds, which the on-line
    supervisor needs (``reconfigure`` not ``"off"``; column 0 of ``thresholds`` is its operating point).
    ``calibration``: the baseline detector's (``options.detector`` not ``"gos"``,
    :func:`lpvjax.sim.blocks.detector.calibrate`).

    Raises
    ------
    ConfigError, DesignFileError
        Naming the offending field.
    """
    o = options
    sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    sc = sc.replace(horizon=o.horizon, dt=o.dt, eval_start=o.eval_start)
    if o.dtype == Dtype.FLOAT64 and not jax.config.read("jax_enable_x64"):
        raise ConfigError(
            "dtype float64 needs JAX's 64-bit mode: call lpvjax.runtime.configure() first "
            "(the CLI does), or use dtype float32"
        )
    n_eval = sc.n_steps - int(
        onset_step(sc.eval_start, sc.dt, sc.n_steps)
    )  # the samples alarms are counted in
    if o.persistence > n_eval:
        raise ConfigError(
            f"persistence {o.persistence} exceeds the {n_eval} samples evaluated (eval_start "
            f"{sc.eval_start:g} s to horizon {sc.horizon:g} s at dt {sc.dt:g} s): no alarm could be raised; "
            "give a smaller persistence or a longer evaluation"
        )
    D, info = prepare_design(
        design, sc.state_feedback, o.layout, o.dtype, sc.input_rotation, collapse=o.collapse
    )
    sensors, tracked = list(info.sensors), list(info.tracked)
    # validate faults and references against the design now (one-line errors before any compile)
    sc.realize(sensors, 0, 1, o.seed, fault_targets(sensors, design_residuals(design) == Residuals.IMU))
    sc.reference_table(tracked)
    for key in ("noise_std", "walk_std"):
        sensor_levels(getattr(sc, key), sensors, f"scenario.disturbance.{key}")
    if o.detector != Detector.GOS and sc.reconfigure != Reconfigure.OFF:
        raise ConfigError(
            f"detector {o.detector!r} with scenario.reconfigure = {sc.reconfigure!r}: the on-line "
            "supervisor isolates with the GOS residuals; use detector 'gos' or reconfigure 'off'"
        )
    detector_cal = check_calibration(o.detector, calibration, info.p) if o.detector != Detector.GOS else None
    p = info.p
    thr = threshold_grid(p, thresholds)
    K = sc.n_steps
    ks = np.arange(K, dtype=np.int32)
    ws = sc.reference_at(ks * sc.dt, tracked)
    chunk = int(min(o.chunk, o.n))
    devices = resolve_devices(o.devices)
    # chunk boundaries (and the config hash) do not depend on the device count; only the compiled batch is padded,
    # to ROW_BLOCK rows per device
    padded = int(math.ceil(chunk / (ROW_BLOCK * devices)) * ROW_BLOCK * devices)
    cfg = StepConfig(
        **info.step_fields(),
        **sc.step_fields(),
        persistence=int(o.persistence),
        J=thr.shape[1],
        dtype=o.dtype,
        layout=o.layout,
        residuals=design_residuals(design),
        cfar=cfar_steps(o, sc.dt, (o.detector,)),
        glr=glr_steps(o, sc.dt, (o.detector,)),
    )
    if cfg.reconfigure == Reconfigure.REPLACE and cfg.residuals != Residuals.IMU:
        raise ConfigError(
            "scenario.reconfigure = 'replace' replaces the isolated sensor by its IMU-driven estimate: it "
            "needs a design with residuals 'imu' ('lpvjax design --residuals imu'); this design's are "
            f"{cfg.residuals!r}: use reconfigure 'accommodate' or 'bank'"
        )
    if cfg.residuals == Residuals.IMU:  # the kinematic filters at the run's step
        D = D._replace(kin=kinematic_design(design, cfg.dt, o.dtype))
        cfg = dataclasses.replace(cfg, kin_timing=kinematic_timing(design, cfg.dt))
        if cfg.kin_timing and cfg.reconfigure in (Reconfigure.ACCOMMODATE, Reconfigure.BANK):
            raise ConfigError(
                f"scenario.reconfigure = '{cfg.reconfigure}': with a sensor suite the loop reads the kinematic "
                "filters' estimate, which the bank's accommodation does not correct; use reconfigure 'replace' "
                "or 'off'"
            )
    supervisor = (
        _supervisor_inputs(design, sc, thresholds, onset_noise, p)
        if cfg.reconfigure != Reconfigure.OFF
        else None
    )
    # initial observer states: s(0) = s_const - Sy @ y(0), s_const = [xi_hat0; Q_0^T xi_hat0; ...]
    xi_hat0 = np.asarray(to_design_state(np.asarray(sc.xhat0, float), info.coordinates))
    s_const = info.restart_state(xi_hat0)
    np_dt = np.dtype(o.dtype)
    init = Init(
        s_const=s_const.astype(np_dt),
        T2=info.T2.astype(np_dt),
        xhat0=np.asarray(sc.xhat0, float).astype(np_dt),
    )
    if sc.integrator_init == IntegratorInit.BUMPLESS and info.m != info.t:
        raise ConfigError(
            f"scenario.integrator_init = 'bumpless' needs as many inputs as tracked outputs "
            f"({info.m} vs {info.t}); use 'zero'"
        )
    return Plan(
        scenario=sc,
        options=o,
        cfg=cfg,
        D=D,
        init=init,
        info=info,
        thresholds=thr,
        ks=ks,
        ws=ws.astype(np_dt),
        k_start=int(onset_step(sc.eval_start, sc.dt, K)),
        chunk=chunk,
        design_hash=design_hash(design),
        cache=cache or COMPILE_CACHE,
        devices=devices,
        padded=padded,
        supervisor=supervisor,
        detector_cal=detector_cal,
        glr=plan_glr(design, cfg, o),
    )


def plan_glr(design, cfg: StepConfig, options: SimOptions):
    """The GLR's traced tables of a run with ``cfg.glr`` (None without: nothing of it is built)."""
    if not cfg.glr:
        return None
    if cfg.residuals != Residuals.IMU:
        raise ConfigError(
            "detector 'glr' reads the IMU-driven kinematic filters' innovations: it needs a design with residuals "
            f"'imu' ('lpvjax design --residuals imu'); this design's are {cfg.residuals!r}"
        )
    N, d = cfg.glr
    return glr_tables(design, cfg.dt, N, d, options.glr_signature, options.dtype)


def _supervisor_inputs(design, sc: Scenario, thresholds: Any, onset_noise: Any, p: int):
    """Fault directions and onset statistics of the supervisor, validated (one-line errors)."""
    need = (
        f"scenario.reconfigure = {sc.reconfigure!r} needs tuned thresholds and their fault-free onset statistics "
        "('lpvjax tune' records them): pass --thresholds THR.json"
    )
    if thresholds is None or onset_noise is None:
        raise ConfigError(need)
    if sc.input_rotation == InputRotation.TRUE:
        raise ConfigError(
            f"scenario.reconfigure = {sc.reconfigure!r} with input_rotation = 'true' mixes an ideal bound into a "
            "fault-tolerant loop; use 'yaw_observer'"
        )
    try:
        mu, sd = (np.asarray(a, float).reshape(p) for a in onset_noise)
    except (TypeError, ValueError):
        raise ConfigError(f"onset statistics: expected (mean, std) of {p} values each; {need}") from None
    if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(sd)) and np.all(sd > 0)):
        raise ConfigError("onset statistics must be finite with std > 0; re-run the threshold tuning")
    c = np.asarray(thresholds, float)
    if not np.all(np.isfinite(c.reshape(p, -1)[:, 0])):
        raise ConfigError(
            f"scenario.reconfigure = {sc.reconfigure!r}: the operating thresholds (column 0) must be finite"
        )
    return fault_directions(design), mu, sd


def realization_inputs(plan: Plan, start: int, count: int) -> tuple[RealInputs, dict[str, np.ndarray]]:
    """Per-realization inputs of realizations ``start .. start+count-1`` and their drawn parameters."""
    sc, cfg = plan.scenario, plan.cfg
    drawn = sc.realize(plan.sensors, start, count, plan.seed, plan.fault_targets)
    fp = to_params(drawn, cfg.dt, cfg.n_steps, np.dtype(cfg.dtype))
    idx = np.arange(start, start + count)
    k_on = fp.k_on.min(axis=1) if cfg.n_faults else np.full(count, cfg.n_steps + 1, np.int32)
    k_split = np.minimum(k_on, onset_step(sc.split_at, cfg.dt, cfg.n_steps))  # min(fault onsets, split_at)
    drawn["plant"] = draw_plant(sc.plant, cfg.params, plan.seed, start, count)
    keys = lambda stream: np.asarray(realization_keys(plan.seed, idx, stream))  # noqa: E731
    wind_p = rotor = key_t = None
    if cfg.wind:  # per-flight Dryden filters and drag coefficients (host, stream WIND_DRAW), traced
        assert sc.wind is not None  # cfg.wind is "the scenario has a wind"
        wind_p, rotor = wind_params(sc.wind, plan.seed, start, count, cfg.dt)
        cast = lambda t: type(t)(*(np.asarray(a, np.dtype(cfg.dtype)) for a in t))  # noqa: E731
        wind_p, rotor, key_t = cast(wind_p), cast(rotor), keys(TURBULENCE)
    real = RealInputs(
        key_d=keys(DISTURBANCE),
        key_n=keys(NOISE),
        faults=fp,
        k_split=k_split.astype(np.int32),
        x0=drawn["x0"].astype(np.dtype(cfg.dtype)),
        plant=PlantParams.from_table(drawn["plant"].astype(np.dtype(cfg.dtype))),
        key_w=keys(WALK),
        key_g=keys(GUST),
        key_t=key_t,
        wind=wind_p,
        rotor=rotor,
        key_i=keys(IMU) if cfg.residuals == Residuals.IMU else None,
        key_a=keys(TILT) if cfg.residuals == Residuals.IMU else None,
        keys={b.NAME: keys(b.STREAM) for b in select(cfg)[0] if hasattr(b, "STREAM")},
    )
    return real, drawn


def pad_batch(tree, size: int):
    """``tree``'s leading axis padded to ``size`` rows by repeating its last row (the compiled batch size)."""

    def f(a):
        a = np.asarray(a)
        if a.shape[0] == size:
            return a
        reps = np.repeat(a[-1:], size - a.shape[0], axis=0)
        return np.concatenate([a, reps], axis=0)

    return jax.tree_util.tree_map(f, tree)


def run_chunk(
    plan: Plan, start: int, count: int, on_compile: Callable[[float], None] | None = None
) -> dict[str, np.ndarray]:
    """Simulate realizations ``start .. start+count-1`` (padded to the plan's chunk size).

    Returns NumPy arrays (the chunk-file layout): ``status (n,)``, ``peaks_<field> (n, p)``,
    ``alarms_<field> (n, p, J)``, ``tracking_<field> (n, t)``, the drawn fault parameters ``fault_*``,
    ``k_split`` and ``compile_s``.  ``on_compile(estimate_s)`` is called before a compilation starts.
    """
    real, drawn = realization_inputs(plan, start, count)
    real_p = pad_batch(real, plan.padded)
    args = (plan.D, plan.init, real_p, plan.params(), plan.ks, plan.ws)
    fn, comp = plan.cache.get(plan.cfg, plan.devices, args, on_compile)
    st = fn(*args)
    acc = st.evaluation.acc
    out = {"status": st.evaluation.status}
    out.update({f"peaks_{k}": v for k, v in acc.peaks._asdict().items()})
    out.update({f"alarms_{k}": v for k, v in acc.alarms._asdict().items()})
    out.update({f"tracking_{k}": v for k, v in acc.tracking._asdict().items()})
    out["tilt"] = acc.tilt
    out["mom"] = acc.mom
    if plan.cfg.reconfigure != Reconfigure.OFF:
        sup = st.supervisor
        out.update(
            {
                "sup_iso": sup.iso,
                "sup_t_alarm": sup.t_alarm,
                "sup_t_decide": sup.t_decide,
                "sup_n_dec": sup.n_dec,
                "sup_corr": sup.corr,
            }
        )
    out = {k: np.asarray(v)[:count] for k, v in out.items()}
    out.update({f"fault_{k}": v for k, v in drawn.items() if k not in ("x0", "plant")})
    if plan.scenario.plant:
        out["plant"] = drawn["plant"]
    out["k_split"] = real.k_split
    out["compile_s"] = np.array(comp)
    return out


def simulate_traces(
    plan: Plan, count: int, start: int = 0, on_compile: Callable[[float], None] | None = None
) -> dict[str, np.ndarray]:
    """Full time series of realizations ``start .. start+count-1`` (for plots; memory ``count x K``).

    Returns arrays ``t (K,)``, ``w (K, t)``, ``x`` (count, K, 12, physical), ``xhat``
    (count, K, 12, physical, from the main observer), ``y`` (count, K, p),
    ``u`` (count, K, 4), ``r`` (count, K, p), ``stat`` (count, K, p: the detector's statistic), ``gust``
    (count, K, 3: the gust acceleration), ``d`` (count, K), ``rho`` (count, K, h) (the design's h vertex
    weights, also when collapsed), ``psi_s`` (count, K, the yaw the scheduling used), ``f`` (count, K, F); with
    ``reconfigure`` on also ``mode`` (count, K) of the supervisor (0 nominal, 1 alarmed, 2 bank member,
    3 accommodated).
    """
    real, _ = realization_inputs(plan, start, count)
    args = (plan.D, plan.init, real, plan.params(), plan.ks, plan.ws)
    _, out = plan.cache.get_traces(plan.cfg, args, on_compile)(*args)
    n = plan.cfg.n
    T2 = np.asarray(plan.info.T2, np.asarray(out["s"]).dtype)
    xi_hat = np.asarray(out["s"])[..., :n] + np.asarray(out["y"]) @ T2.T
    coords = plan.cfg.coordinates
    xhat = jax.vmap(jax.vmap(lambda v: from_design_state(v, coords)))(xi_hat)
    res = {
        k: np.asarray(out[k])
        for k in (
            "x",
            "y",
            "u",
            "r",
            "d",
            "f",
            "rho",
            "psi_s",
            "mode",
            "stat",
            "gust",
            "wind",
            "nu",
            "u_m",
            "dR",
            *TRACES,
        )
        if k in out
    }
    res["xhat"] = np.asarray(xhat)
    res["t"] = plan.ks * plan.cfg.dt
    res["w"] = np.asarray(plan.ws)
    return res


def run_config_hash(
    design,
    scenario: Scenario | str,
    options: SimOptions,
    thresholds: Any = None,
    onset_noise: Any = None,
    calibration: Any = None,
) -> str:
    """The configuration hash a run of these inputs records (``run.json`` ``config_hash``), without running it."""
    return config_hash(
        make_plan(
            design, scenario, options, thresholds, onset_noise=onset_noise, calibration=calibration
        ).config()
    )


def simulate(
    design,
    scenario: Scenario | str,
    options: SimOptions | None = None,
    *,
    thresholds: Any = None,
    chunk_dir: str | Path | None = None,
    cache: CompileCache | None = None,
    onset_noise: Any = None,
    calibration: Any = None,
    **overrides: Any,
) -> SimResult:
    """Monte Carlo closed-loop simulation of ``options.n`` realizations of a scenario.

    Reports to the enclosing :func:`lpvjax.progress.reporting` block (silent outside one): a progress bar on
    stderr (rate and ETA without compile time; the enclosing computation's bar when it gives one) and a line
    ``compiling (one-time, ~N s)...`` before each compilation (to its log, else the bar's stream).

    Parameters
    ----------
    design : Design
        Loaded or synthesized design (its typed parts, ``.meta``, ``.hash``).
    scenario : Scenario or str
        A :class:`~lpvjax.sim.scenarios.Scenario`, a built-in name or a TOML path.
    options : SimOptions, optional
        How to run it; keyword ``overrides`` (``n=100, seed=1, ...``) build or change it.
    thresholds : array_like, optional
        ``(p,)`` thresholds (column 0 of the grid) or a full ``(p, J)`` grid; default log-spaced grid.
    chunk_dir : path, optional
        Save each finished chunk there (atomically) and reuse chunks already there (resume); refuses
        chunks of a different configuration.
    cache : CompileCache, optional
        Where compiled functions are kept (default: the process's cache).
    onset_noise : (mean, std), optional
        Fault-free onset statistics of the tuned thresholds (``payload["onset_noise"]`` of ``lpvjax tune``):
        needed by the on-line supervisor (``reconfigure`` not ``"off"``), ignored otherwise.
    calibration : dict, optional
        A baseline detector's calibration (``options.detector`` not ``"gos"``; keys ``r_mean``, ``r_std``,
        ``innov_rms`` from :func:`lpvjax.sim.blocks.detector.calibrate` of fault-free flights).

    Returns
    -------
    SimResult

    Raises
    ------
    ConfigError, DesignFileError
    """
    options = (options or SimOptions()).replace(**overrides) if overrides else (options or SimOptions())
    t_wall = time.perf_counter()
    plan = make_plan(design, scenario, options, thresholds, cache, onset_noise, calibration)
    return drive(plan, design, MemorySink(), chunk_dir=chunk_dir, t_wall=t_wall)


@dataclasses.dataclass
class ChunkCounts:
    """How the chunks of a run were obtained: compile time, chunks computed and chunks read back (resumed)."""

    compile_s: float = 0.0
    computed: int = 0
    resumed: int = 0


@dataclasses.dataclass
class Run:
    """A finished chunk loop, as :func:`drive` hands it to its sink."""

    plan: Plan
    design: Any
    config_hash: str
    counts: ChunkCounts
    run_wall: float  # seconds of the chunk loop
    t_wall: float  # perf_counter() at the start of the run (wall_s)
    compiling: Callable[[float], None]  # the compile notice (for the traces' compilation)


class Sink(Protocol):
    """Where :func:`drive` puts a run's chunks: ``add`` each as it is done (the chunk's arrays with ``keep``, else
    its file in the chunk store), then ``finish`` once, which returns the run's result."""

    keep: bool

    def add(self, start: int, part: Any) -> None: ...

    def finish(self, run: Run) -> Any: ...


@dataclasses.dataclass
class Tally:
    """Additive over chunks: realizations per status and the start-up check's counts
    (:func:`lpvjax.sim.startup.startup_counts`), so a run written chunk by chunk is flagged as one held in
    memory."""

    status: dict[str, int] = dataclasses.field(default_factory=lambda: {s: 0 for s in STATUS})
    n_free: int = 0
    hits: Any = 0

    def add(self, res: SimResult, scenario: Scenario) -> None:
        for s in STATUS:
            self.status[s] += int((res.table["status"] == s).sum())
        nf, h = startup_counts(res, scenario)
        self.n_free, self.hits = self.n_free + nf, self.hits + h


def drive(
    plan: Plan,
    design,
    sink: Sink,
    *,
    chunk_dir: str | Path | None = None,
    t_wall: float | None = None,
) -> Any:
    """Run every chunk of ``plan`` into ``sink`` and return what the sink makes of them.

    Owns what every run shares: the chunk store (``chunk_dir``: finished chunks written atomically, reused on a
    re-run, refused when of another configuration), the progress bar and log lines, the compile notices and
    the timings; the sink owns the result (:class:`MemorySink`, :class:`lpvjax.sim.stream.FolderSink`,
    :class:`lpvjax.sim.multi.DetectorSink`).
    """
    t_wall = time.perf_counter() if t_wall is None else t_wall
    conf = plan.config()
    chash = config_hash(conf)
    store = open_store(chunk_dir, conf, chash) if chunk_dir is not None else None
    prog, say, compiling, owned = run_reporting(plan.n)
    counts = ChunkCounts()
    t_run = time.perf_counter()
    for start, part in _chunks(plan, store, prog, say, compiling, counts, sink.keep):
        sink.add(start, part)
    run_wall = time.perf_counter() - t_run
    if owned:
        prog.close()
    return sink.finish(Run(plan, design, chash, counts, run_wall, t_wall, compiling))


@dataclasses.dataclass
class MemorySink:
    """The chunks held in memory and assembled into one :class:`SimResult` (:func:`simulate`)."""

    keep: bool = True
    parts: list = dataclasses.field(default_factory=list)

    def add(self, start: int, part: Any) -> None:
        self.parts.append(part)

    def finish(self, run: Run) -> SimResult:
        plan = run.plan
        res = assemble(plan, self.parts)
        self.parts = []
        tally = Tally()
        tally.add(res, plan.scenario)
        meta = run_meta(run, plan, run.config_hash, tally)
        if plan.options.traces:
            res.traces = simulate_traces(plan, min(plan.options.traces, plan.n), on_compile=run.compiling)
        meta["wall_s"] = time.perf_counter() - run.t_wall
        res.meta = meta
        return res


def run_reporting(n: int):
    """``(prog, say, compiling, owned)`` of a run of ``n`` realizations, from :func:`lpvjax.progress.ambient`:
    its progress bar (the enclosing computation's bar when it gives one, else its own), the log line (the
    reporter's log, else the bar's stream), the compile notice, and whether the run made the bar (and closes
    it)."""
    rep = ambient()
    prog = rep.bar if rep.bar is not None else rep.open(n, "realizations")
    say = prog.wrap(rep.log or prog.write)

    def compiling(estimate: float) -> None:
        say(f"compiling (one-time, ~{estimate:.0f} s)...")

    return prog, say, compiling, rep.bar is None


def _chunks(plan: Plan, store: Path | None, prog: Progress, say, compiling, counts: ChunkCounts, keep: bool):
    """Yield ``(start, part)`` for every chunk, computed or read back from ``store`` (resume); a computed chunk
    is written to ``store`` first.  With ``keep=False`` a part is read back from its file only when asked."""
    n = plan.n
    for ci, a in enumerate(range(0, n, plan.chunk)):
        cnt = min(plan.chunk, n - a)
        path = store / f"chunk_{ci:06d}.npz" if store is not None else None
        part = read_chunk(path, say) if path is not None and path.exists() else None
        if part is not None:
            counts.resumed += 1
            prog.update(cnt, computed=False)
        else:
            part = run_chunk(plan, a, cnt, compiling)
            counts.compile_s += float(part["compile_s"])
            counts.computed += 1
            if path is not None:
                atomic_savez(path, **part)
            prog.update(cnt, exclude=float(part["compile_s"]))
        yield a, (part if keep else path)


def run_meta(run: Run, view: Plan, chash: str, tally: Tally) -> dict:
    """``run.json``'s record of a run of ``view`` (configuration, versions, timings), with the warnings of its
    realizations that are not ok and of a start-up transient (also issued as a :class:`RuntimeWarning`)."""
    options, n, counts = view.options, view.n, run.counts
    run_s = max(run.run_wall - counts.compile_s, 1e-12)
    meta = {
        "persistence": view.cfg.persistence,
        "eval_start": view.scenario.eval_start,
        "horizon": view.scenario.horizon,
        "dt": view.scenario.dt,
        "n_steps": view.cfg.n_steps,
        "seed": view.seed,
        "n": n,
        "chunk": view.chunk,
        "early_window": options.early_window,
        "dtype": options.dtype,
        "layout": options.layout,
        "devices": view.devices,
        "backend": jax.default_backend(),
        "vertex_collapse": dict(view.info.collapse),
        "scenario": view.scenario.to_dict(),
        "scenario_name": view.scenario.name,
        "design_hash": view.design_hash,
        "config_hash": chash,
        "chunk_layout": CHUNK_LAYOUT,
        "residuals": view.cfg.residuals,
        "sensors": list(view.info.sensors),
        "tracked": list(view.info.tracked),
        "incidence": np.asarray(as_design(run.design).incidence).tolist(),
        "status_counts": dict(tally.status),
        "versions": versions(),
        "compile_s": counts.compile_s,
        "realizations_per_s": (n - counts.resumed * view.chunk) / run_s if counts.computed else None,
        "chunks_computed": counts.computed,
        "chunks_resumed": counts.resumed,
    }
    bad = n - tally.status["ok"]
    if bad:
        meta["warning"] = f"{bad} realizations not ok (diverged/nonfinite): flagged in 'status'"
    startup = startup_message(
        tally.n_free, np.asarray(tally.hits), view.scenario, view.sensors, view.options.detector
    )
    if startup:
        meta["startup_warning"] = startup
        warnings.warn(startup, RuntimeWarning, stacklevel=5)  # the caller of simulate / simulate_to / ...
    return meta
