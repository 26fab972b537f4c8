"""Grid sweeps: resumable point runs and their aggregation into cell metrics and a report.

Each point (:mod:`lpvjax.evaluate.sweep.spec`) runs ``n`` realizations with the *same* seed (common random
numbers: paired comparisons across points, smoother curves) and is written atomically to
``OUT/points/<hash>.parquet``, the hash covering everything that shapes the point (spec values, thresholds,
design hash), so a re-run skips finished points and a changed spec never reuses stale ones.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..choices import Detector, Engine, Reconfigure, Residuals, Rule, detector_info, values
from ..design.resolve import resolve_design
from ..errors import ConfigError, SynthesisError
from ..io import (
    INTEGRITY,
    MANIFEST,
    atomic_write_checked_table,
    atomic_write_json,
    config_hash,
    file_sha256,
    folder_lock,
    json_integrity_problem,
    read_checked_table,
    take_recovery_notes,
    with_integrity,
)
from ..progress import Progress, ambient, reporting
from ..sim import Scenario, threshold_grid
from ..sim.blocks.cfar import hash_record
from ..sim.blocks.glr import hash_record as glr_hash_record
from ..sim.faults import fault_targets, target_name
from .decisions.isolation import directional_inputs
from .decisions.metrics import cell_metrics
from .decisions.points import CELL_KEYS, SWEEP_DTYPE, Point, detectors_runner, simulate_point
from .decisions.thresholds import required_runs
from .decisions.tune import (
    Thresholds,
    TuneRequest,
    check_fixed_thresholds,
    detector_calibration,
    load_thresholds,
    tune,
    tuning_scenario,
)
from .decisions.tune_group import tune_detectors
from .report.outputs import current_outputs, write_sweep_outputs
from .sweep.design_cache import resolve_named
from .sweep.engines import Job, SerialEngine
from .sweep.groups import PointInputs, compute_point, group_jobs, group_key  # noqa: F401 -- re-exported
from .sweep.spec import POINT_LAYOUT, SweepSpec, expand
from .sweep.spec_checks import check_scenario_designs, check_tune_n

__all__ = ["run_sweep", "SweepRun", "compute_point"]


@dataclasses.dataclass
class SweepRun:
    """What a sweep produced (tables in memory; files under ``out``)."""

    out: Path
    spec: SweepSpec
    decided: pd.DataFrame
    #: The cell metrics (:attr:`metrics`); ``None`` until first read when ``metrics_fn`` computes them.
    metrics_table: pd.DataFrame | None
    thresholds: dict
    designs: dict
    ran: int
    skipped: int
    wall_seconds: float
    files: list[Path]
    #: Design name -> where it came from (the folder it was loaded from; "given" for designs passed in).
    design_paths: dict = dataclasses.field(default_factory=dict)
    #: Point hash -> seconds its run spent compiling (points simulated in this run only).
    compile_seconds: dict = dataclasses.field(default_factory=dict)
    #: Design name -> its record (config, cache key, path, design hash, status, reason), infeasible designs of
    #: ``[designs]`` included (:func:`lpvjax.evaluate.sweep.design_cache.resolve_named`); in ``manifest.json``.
    design_records: dict = dataclasses.field(default_factory=dict)
    #: Point hash -> the :class:`~lpvjax.evaluate.sweep.groups.PointInputs` its flights were simulated with (every
    #: point of the grid), so that one of its flights can be flown again (the report's representative flight).
    point_inputs: dict = dataclasses.field(default_factory=dict)
    #: The point runner its points were simulated with (:func:`simulate_point` with the sweep's keywords bound, or
    #: a test's stand-in); ``None``: not recorded.
    runner: Callable | None = None
    #: The report in ``out`` was current and kept, not written again (its wall time is the run's that wrote it).
    report_kept: bool = False
    #: Computes the cell metrics on first read of :attr:`metrics` (a re-run whose report is current needs none).
    metrics_fn: Callable[[], pd.DataFrame] | None = dataclasses.field(default=None, repr=False)

    @property
    def metrics(self) -> pd.DataFrame:
        """Every metric of every cell, tidy (:func:`lpvjax.evaluate.decisions.metrics.cell_metrics`)."""
        if self.metrics_table is None:
            if self.metrics_fn is None:
                raise ValueError("this SweepRun has neither metrics nor a way to compute them")
            self.metrics_table = self.metrics_fn()
        return self.metrics_table


def _read_point(path: Path, record: dict) -> pd.DataFrame | None:
    """A finished point's table, or ``None`` (after a warning, shown with ``--quiet`` too) when its file is
    damaged, is of another point (``record``: key, n, seed, dtype, design hash) or fails its checksum: it is
    recomputed."""
    tab, problem = read_checked_table(path, record)
    if tab is None:
        warnings.warn(f"{path} is {problem}; recomputing this point", stacklevel=2)
        path.unlink(missing_ok=True)
    return tab


def _point_record(cfg: dict, phash: str) -> dict:
    """What a point file says it is (checked on every read): its key, n, seed, dtype and design hash."""
    return {"key": phash, "n": cfg["n"], "seed": cfg["seed"], "dtype": cfg["dtype"], "design": cfg["design"]}


def _thresholds_record(spec: SweepSpec, design: Any, dname: str, path: Path, n: int, seed: int) -> dict:
    """What a cached thresholds file says it is (checked on every read): its key, n, seed, dtype, design hash."""
    return {
        "key": path.stem,
        "n": n,
        "seed": seed,
        "dtype": spec.dtype,
        "design": getattr(design, "hash", dname),
    }


def _cached(path: Path, record: dict) -> bool:
    """Whether the thresholds cache ``path`` holds sound thresholds of ``record``; a damaged or swapped file is
    removed after a warning (shown with ``--quiet`` too), so that they are tuned again."""
    if not path.exists():
        return False
    problem = json_integrity_problem(path, record)
    if problem is None:
        return True
    warnings.warn(f"thresholds cache {path} is {problem}; tuning them again", stacklevel=3)
    path.unlink(missing_ok=True)
    return False


def _load_cached(path: Path, design: Any) -> dict:
    """Cached thresholds, checked (:func:`load_thresholds`), without their integrity record."""
    d = load_thresholds(path, design)
    d.pop(INTEGRITY, None)
    return d


def _rule_inputs(design: Any, thresholds: Thresholds, spec: SweepSpec) -> dict:
    """What the directional rule needs: the design's fault directions and the tuned onset statistics."""
    if Rule.DIRECTIONAL not in spec.rules:
        return {}
    mean, std = thresholds.require_onset_noise(
        f"{spec.source}: [sweep] rules: 'directional'", "re-tune them, or leave 'directional' out of rules"
    )
    return directional_inputs(design, (np.asarray(mean, float), np.asarray(std, float)))


def _supervisor_inputs(scen: dict, thresholds: Thresholds, spec: SweepSpec) -> dict:
    """The on-line supervisor's onset statistics, for a variant that reconfigures (else nothing)."""
    if scen.get("reconfigure", Reconfigure.OFF) == Reconfigure.OFF:
        return {}
    mean, std = thresholds.require_onset_noise(
        f"{spec.source}: reconfigure = {scen['reconfigure']!r}", "re-tune them"
    )
    return {"onset_noise": (np.asarray(mean, float), np.asarray(std, float))}


def _calibration_inputs(detector: str, gos_thresholds: Thresholds | None) -> dict:
    """The runner keywords of a baseline detector's points: its calibration, from the GOS tuning flights."""
    if not detector_info(detector).calibrated:
        return {}
    payload = None if gos_thresholds is None else gos_thresholds.payload
    return {"calibration": detector_calibration(payload, f"detector {detector!r}: the GOS thresholds")}


def _thresholds_for(
    spec: SweepSpec,
    design: Any,
    dname: str,
    persistence: int,
    out: Path,
    runner,
    scenario: dict,
    detector: str = Detector.GOS,
    calibration: dict | None = None,
) -> Thresholds:
    if spec.threshold_file is not None and detector == Detector.GOS:
        d = load_thresholds(
            spec.threshold_file, design
        )  # a file of another design: warned, and said in the report
        h, mine = d.get("design_hash"), getattr(design, "hash", None)
        if h and mine and h != mine:
            d["design_note"] = (
                f"the thresholds file {spec.threshold_file} was tuned on design {h[:12]}..., not on "
                f"design {dname} ({mine[:12]}...): its false-alarm target holds for that design"
            )
        return Thresholds.of(d)
    path, n, tseed, scenario = _tune_path(
        spec, design, dname, persistence, out, scenario, detector, calibration
    )
    record = _thresholds_record(spec, design, dname, path, n, tseed)
    if _cached(path, record):
        return Thresholds.of(_load_cached(path, design))
    mode = "" if spec.confidence is None else f", {100 * spec.confidence:g} % confidence"
    what = "" if detector == Detector.GOS else f", detector {detector}"
    ambient().say(
        f"tune: {dname}, persistence {persistence}{what}: {n} fault-free flights for FAR {spec.far:g} "
        f"({spec.correction}{mode})"
    )
    request = _tune_request(spec, n, tseed, persistence, scenario, detector, calibration)
    payload = tune(design, request, runner=runner)
    atomic_write_json(path, with_integrity(payload, record))
    return Thresholds.of(_load_cached(path, design))


def _tune_request(
    spec: SweepSpec,
    n: int,
    seed: int,
    persistence: int,
    scenario: dict,
    detector: str,
    calibration: dict | None,
) -> TuneRequest:
    """The tuning of one loop and detector that the spec's ``[thresholds]`` asks for (validation seed
    ``seed + 1``)."""
    return TuneRequest(
        n,
        seed,
        spec.far,
        persistence,
        spec.correction,
        validate_n=spec.validate_n,
        validate_seed=seed + 1,
        scenario=scenario,
        level=spec.level,
        confidence=spec.confidence,
        detector=detector,
        det_calibration=calibration,
    )


def _tune_path(
    spec: SweepSpec,
    design: Any,
    dname: str,
    persistence: int,
    out: Path,
    scenario: dict,
    detector: str,
    calibration: dict | None,
) -> tuple[Path, int, int, dict]:
    """Where a loop's tuned thresholds are cached (``out/thresholds/<hash>.json``), and the tuning's flights, seed
    and scenario: ``(path, n, seed, scenario)``."""
    scenario = tuning_scenario(scenario)  # a reconfiguring variant shares the thresholds of its loop without
    p = design.p
    need = required_runs(spec.far, p, spec.correction, confidence=spec.confidence)
    n = spec.tune_n if spec.tune_n is not None else 2 * need
    tseed = (
        spec.tune_seed if spec.tune_seed is not None else spec.seed + 1_000_003
    )  # disjoint from evaluation seed
    cfg = {
        "far": spec.far,
        "correction": spec.correction,
        "n": n,
        "seed": tseed,
        "persistence": persistence,
        "validate_n": spec.validate_n,
        "scenario": scenario,
        "design": getattr(design, "hash", dname),
        "confidence": spec.confidence,
        "dtype": spec.dtype,
        "detector": detector,
        "calibration": calibration,
        **hash_record(detector),  # the CFAR windows (code defaults): other windows, other thresholds
        **glr_hash_record(detector),  # the GLR's window and onsets likewise
    }
    return out / "thresholds" / f"{config_hash(cfg)}.json", n, tseed, scenario


def _tune_baselines(
    spec: SweepSpec,
    design: Any,
    dname: str,
    persistence: int,
    out: Path,
    runner,
    scenario: dict,
    detectors: Sequence[str],
    calibration: dict | None,
) -> None:
    """Tune the baselines of one loop whose thresholds are not cached yet on one set of flights (tuning, then
    validation: :func:`~lpvjax.evaluate.decisions.tune_group.tune_detectors`) and cache each in its own file."""
    paths = {  # a detector without a calibration is hashed without one, as its own tuning is (_thresholds_for)
        d: _tune_path(
            spec,
            design,
            dname,
            persistence,
            out,
            scenario,
            d,
            calibration if detector_info(d).calibrated else None,
        )
        for d in detectors
    }
    records = {d: _thresholds_record(spec, design, dname, p, n, s) for d, (p, n, s, _) in paths.items()}
    todo = [d for d in detectors if not _cached(paths[d][0], records[d])]
    if len(todo) < 2 or detectors_runner(runner) is None:  # one at a time (_thresholds_for)
        return
    _, n, tseed, scen = paths[todo[0]]
    ambient().say(
        f"tune: {dname}, persistence {persistence}, detectors {', '.join(todo)} on the same flights: {n} "
        f"fault-free flights for FAR {spec.far:g} ({spec.correction})"
    )
    request = _tune_request(spec, n, tseed, persistence, scen, todo[0], calibration)
    payloads = tune_detectors(design, request, todo, runner=runner)
    for d, payload in zip(todo, payloads):
        atomic_write_json(paths[d][0], with_integrity(payload, records[d]))


def _holding_out(fn: Callable) -> Callable:
    """``fn(spec, out, ...)`` with ``out`` locked (:func:`lpvjax.io.folder_lock`; free when the caller holds it)."""

    @functools.wraps(fn)
    def locked(spec: SweepSpec, out: str | Path, *args: Any, **kwargs: Any) -> Any:
        with folder_lock(out):
            return fn(spec, out, *args, **kwargs)

    return locked


@_holding_out
def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    runner: Callable | None = None,
    designs: dict[str, Any] | None = None,
    report: bool = True,
    engine: Any | None = None,
    design_cache: str | Path | None = None,
    keep_report: bool = False,
    figure_formats: Sequence[str] = (),
) -> SweepRun:
    """Run (or resume) a sweep and write its outputs.

    Reports to the enclosing :func:`lpvjax.progress.reporting` block (silent outside one; the CLI opens one):
    informational lines, a progress bar over the tuning flights of each loop, then one over the points.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        Output folder; ``points/`` holds finished points.  Locked while the sweep runs (:func:`lpvjax.io.folder_lock`).
    runner : callable, optional
        Replaces :func:`lpvjax.evaluate.decisions.points.simulate_point` (tests).
    designs : dict, optional
        Name -> Design, replacing the spec's design paths (tests).
    report : bool
        Write results.parquet, summary.csv, figures and report.md.
    engine : SerialEngine or DaskEngine, optional
        Where the points run (:mod:`lpvjax.evaluate.sweep.engines`; default: serially in this process).  Tuning
        always runs here, before the points; the caller closes the engine.
    design_cache : path, optional
        Cache folder of the ``[designs.<name>]`` designs (``--design-cache``; default: the spec's
        ``[sweep] design_cache``, else ``out/designs``).  An infeasible design is left out of the sweep and
        listed in the report; when every one is infeasible, :class:`SynthesisError`.
    keep_report : bool
        Refuse (:class:`ConfigError`, before any tuning or flight) to replace a report in ``out`` that was
        made from designs of other contents than this run's (a design folder whose files changed): the CLI
        without ``--force``.
    figure_formats : sequence of str
        Formats the figures are written in besides PNG (:class:`lpvjax.choices.FigureFormat`).

    A re-run that simulates nothing keeps the report in ``out`` when it is current: its manifest records the
    same points, spec, designs, thresholds file, figure formats and package code, and every file of the set
    is intact (:func:`lpvjax.evaluate.report.outputs.current_outputs`).

    Returns
    -------
    SweepRun
    """
    run = runner or simulate_point
    if (
        runner is None or spec.dtype != SWEEP_DTYPE
    ):  # the tuning's and the points' simulations in the spec's dtype
        run = functools.partial(run, dtype=spec.dtype)
    out = Path(out)
    t0 = time.perf_counter()
    _recover_outputs(out)
    _check_threshold_file(spec)
    designs, where, records = _sweep_designs(spec, out, designs, design_cache)
    if keep_report:
        _check_report_designs(out, records)
        _check_report_thresholds(out, spec)
    sensors, tracked = _common_outputs(designs)
    for d in designs.values():  # enough tuning flights: said with the spec's line, before any flight
        check_tune_n(spec, d.p)
    check_scenario_designs(spec, designs)  # replace needs IMU designs; an imu table none reads
    targets = fault_targets(
        sensors, all(getattr(d, "residuals", "") == Residuals.IMU for d in designs.values())
    )
    points = expand(spec, sensors, list(designs), targets)
    eng = engine if engine is not None else SerialEngine()
    _warm_engine(eng, run, spec, points, designs)
    tuned = _tune_points(spec, points, designs, out, run)
    prog = ambient().open(len(points), "points")
    kept: dict[str, dict] = {}  # point hash -> what its file says it is
    inputs: dict[str, PointInputs] = {}  # point hash -> what its flights are simulated with
    tables, jobs, same, skipped = _plan_points(
        spec, points, designs, tuned, out / "points", run, prog, kept, inputs
    )
    ran, reused, compiled = _run_points(eng, jobs, same, designs, tables, out / "points", prog, kept)
    prog.close()
    decided = pd.concat([tables[i] for i in sorted(tables)], ignore_index=True)  # the grid's order
    metrics = functools.partial(
        cell_metrics,
        decided,
        by=CELL_KEYS,
        level=spec.level,
        method=spec.method,
        seed=spec.seed,
        tracked=tracked,
    )
    # one wall time, stated by the report and printed by the CLI: tuning, simulation and aggregation
    # (writing the report's files and figures afterwards is not included)
    result = SweepRun(
        out,
        spec,
        decided,
        None,
        _thresholds_table(tuned.thresholds),
        designs,
        ran,
        skipped + reused,
        time.perf_counter() - t0,
        [],
        design_paths=where,
        compile_seconds=compiled,
        design_records=records,
        metrics_fn=metrics,
        point_inputs=inputs,
        runner=run,
    )
    if report:
        if ran == 0 and (files := current_outputs(result, figure_formats)) is not None:
            ambient().say(
                f"report: {out / 'report.md'} is current (same points, spec, designs and code); kept"
            )
            result.files, result.report_kept = files, True
        else:
            result.metrics  # noqa: B018 -- computed inside the wall time
            result.wall_seconds = time.perf_counter() - t0
            result.files = write_sweep_outputs(result, sensors, figure_formats)
    return result


def _recover_outputs(out: Path) -> None:
    """Say which output set an interrupted run left half-written was completed or discarded (by ``out``'s lock,
    with the temporary files that run left)."""
    for what in take_recovery_notes(out):  # an interrupted report: completed or discarded
        ambient().say(f"report: {what} (interrupted earlier)")


def _check_report_designs(out: Path, records: dict[str, dict]) -> None:
    """Refuse to replace the report in ``out`` when one of its designs (by name) had another design hash than
    the design of that name now: its folder's contents changed, so the report is of another sweep."""
    try:
        old = json.loads((out / MANIFEST).read_text())
        was = {r["name"]: r.get("design_hash") for r in old.get("designs", []) if isinstance(r, dict)}
    except (OSError, ValueError, AttributeError, KeyError, TypeError):
        return  # no report (or none this check can read: the CLI's guard words a damaged one)
    for name, rec in records.items():
        h, now = was.get(name), rec.get("design_hash")
        if isinstance(h, str) and isinstance(now, str) and h != now:
            where = rec.get("path") or name
            raise ConfigError(
                f"--out {out} holds the report of design {name} {h[:12]}..., but {where} now holds design "
                f"{now[:12]}... (its files changed); give another --out, or pass --force to replace the report"
            )


def _check_report_thresholds(out: Path, spec: SweepSpec) -> None:
    """Refuse to replace the report in ``out`` when it was made with the same thresholds file (the spec hash
    covers its path) of other contents: the report is of other thresholds."""
    if spec.threshold_file is None:
        return
    try:
        h = json.loads((out / MANIFEST).read_text()).get("threshold_file_sha256")
    except (OSError, ValueError, AttributeError):
        return  # no report (or none this check can read: the CLI's guard words a damaged one)
    now = file_sha256(spec.threshold_file)
    if isinstance(h, str) and h != now:
        raise ConfigError(
            f"--out {out} holds the report of thresholds file {spec.threshold_file} as it was ({h[:12]}...), "
            f"but the file now holds other thresholds ({now[:12]}...); give another --out, or pass --force "
            "to replace the report"
        )


def _check_threshold_file(spec: SweepSpec) -> None:
    """A fixed thresholds file (``[thresholds] file``, ``--thresholds``) fits the sweep, before any work: GOS
    thresholds, tuned at the step of every variant and at every persistence of the grid."""
    if spec.threshold_file is None:
        return
    d = load_thresholds(spec.threshold_file)
    what = f"thresholds file {spec.threshold_file}"
    default_dt = Scenario.__dataclass_fields__["dt"].default
    persistence = tuple(int(k) for k in spec.grid.get("persistence", [1]))
    check_fixed_thresholds(d, what, persistence=persistence, detector=Detector.GOS)
    for v in spec.grid.get("variant", ["default"]):
        check_fixed_thresholds(d, what, dt=float(spec.variant_scenario(v).get("dt", default_dt)))


def _sweep_designs(
    spec: SweepSpec,
    out: Path,
    designs: dict[str, Any] | None,
    design_cache: str | Path | None,
) -> tuple[dict, dict, dict]:
    """The sweep's designs, where each came from and its record: ``(designs, where, records)``."""
    records: dict[str, dict] = {}
    if designs is None and spec.named_designs:
        cache = Path(design_cache if design_cache is not None else spec.design_cache or out / "designs")
        designs, records = resolve_named(spec.named_designs, cache)
        if not designs:
            raise SynthesisError(
                "every design of [designs] is infeasible, nothing to sweep: "
                + "; ".join(f"{n}: {r['reason']}" for n, r in records.items())
                + f" (cached in {cache}; delete an entry to retry)"
            )
        for n, r in records.items():  # a warning (shown with --quiet too): the sweep goes on without it
            if r["status"] != "ok":  # stacklevel 3: the caller of run_sweep
                warnings.warn(
                    f"design {n} is infeasible, left out of the sweep (the report lists it; cached in "
                    f"{r['path']}, delete it to try again): {r['reason']}",
                    stacklevel=3,
                )
        where = {name: getattr(d, "origin", "") for name, d in designs.items()}
    elif designs is None:
        designs = {
            ("default" if p is None else str(p)): resolve_design(p, out / "design") for p in spec.designs
        }
        where = {name: getattr(d, "origin", "") for name, d in designs.items()}
    else:
        where = {name: "given (in memory)" for name in designs}
    where = {name: relative_origin(w, out) for name, w in where.items()}
    for name, d in designs.items():  # designs given as folders (or in memory): their record too
        records.setdefault(
            name,
            {
                "name": name,
                "source": "folder" if where[name] != "given (in memory)" else "given",
                "path": where[name],
                "design_hash": getattr(d, "hash", None),
                "config": (getattr(d, "meta", None) or {}).get("config"),
                "status": "ok",
            },
        )
    return designs, where, records


def relative_origin(origin: str, out: Path) -> str:
    """A design's origin (``"/abs/folder"`` or ``"/abs/folder (cached)"``) with the folder relative to the
    output folder ``out``, so the report and its manifest stay true when the results are moved with their
    designs (the design hash beside it says which design it was); anything else unchanged."""
    folder, sep, rest = origin.partition(" (")
    if not os.path.isabs(folder):
        return origin
    return os.path.relpath(folder, Path(out).resolve()) + sep + rest


def _common_outputs(designs: dict[str, Any]) -> tuple[list[str], list[str]]:
    """The sensors and tracked outputs every design shares (designs that differ: :class:`ConfigError`)."""
    sensors: list[str] | None = None
    tracked: list[str] | None = None
    for d in designs.values():
        s, t = list(d.sensors), list(d.tracked)
        if sensors is not None and (s != sensors or t != tracked):
            raise ConfigError(
                f"[design] paths: designs have different sensors or tracked outputs "
                f"({sensors}/{tracked} vs {s}/{t})"
            )
        sensors, tracked = s, t
    if sensors is None or tracked is None:
        raise ConfigError("[design]: the sweep has no design")
    return sensors, tracked


def _warm_engine(
    eng: Any, run: Callable, spec: SweepSpec, points: list[Point], designs: dict[str, Any]
) -> None:
    """Let the engine's workers compile the points' shape while this process tunes (dummy thresholds)."""
    if points:  # Dask: every worker compiles the points' shape while this process tunes (dummy thresholds)
        pt0, d0 = points[0], designs[points[0].design]
        p0 = d0.p
        dummy = threshold_grid(p0, np.ones(p0), scales=spec.scales, threshold_scale=pt0.threshold_scale)
        scen = tuning_scenario(spec.variant_scenario(pt0.variant))
        group = [q for q in points if group_key(q) == group_key(pt0)]  # its detectors fly in one pass
        multi = detectors_runner(run)
        if len(group) > 1 and multi is not None:  # (a loop that reconfigures has no baselines: expand)
            cal = {k: [1.0] * p0 for k in ("r_mean", "r_std", "innov_rms")}
            eng.warm(multi, (eng.share(d0), group, spec.n, spec.seed, [dummy] * len(group), scen, cal))
        else:
            eng.warm(run, (eng.share(d0), pt0, spec.n, spec.seed, dummy, scen))


@dataclasses.dataclass
class _Tuned:
    """Per ``(design, persistence, variant, detector)``: the thresholds, the directional rule's inputs and a
    baseline detector's calibration."""

    thresholds: dict[tuple[str, int, str, str], Thresholds] = dataclasses.field(default_factory=dict)
    rules: dict[tuple[str, int, str, str], dict] = dataclasses.field(default_factory=dict)
    calibration: dict[tuple[str, int, str, str], dict] = dataclasses.field(default_factory=dict)


def _tune_points(
    spec: SweepSpec,
    points: list[Point],
    designs: dict[str, Any],
    out: Path,
    run: Callable,
) -> _Tuned:
    """The thresholds of every loop (design, persistence, variant) and detector the points use, tuned or read."""
    tuned = _Tuned()
    thr_cache, rule_cache, cal_cache = tuned.thresholds, tuned.rules, tuned.calibration

    def tuned_on(variant: str) -> str:
        """The variant whose loop a variant's thresholds are tuned on (``[thresholds] tune_variant``)."""
        if (
            spec.tune_variant is None
            or spec.variant_scenario(variant).get("reconfigure", Reconfigure.OFF) != Reconfigure.OFF
        ):
            return variant
        return spec.tune_variant

    def thresholds_of(pt: Point, detector: str) -> None:
        key = (pt.design, pt.persistence, pt.variant, detector)
        if key in thr_cache:
            return
        if tuned_on(pt.variant) != pt.variant:  # shared with the tuning variant (same thresholds, same file)
            src = dataclasses.replace(pt, variant=tuned_on(pt.variant))
            thresholds_of(src, detector)
            skey = (pt.design, pt.persistence, src.variant, detector)
            thr_cache[key], cal_cache[key], rule_cache[key] = (
                thr_cache[skey],
                cal_cache[skey],
                rule_cache[skey],
            )
            return
        if detector != Detector.GOS:  # calibrated on the GOS tuning flights of the same loop
            thresholds_of(pt, Detector.GOS)
        cal_cache[key] = _calibration_inputs(detector, thr_cache.get(key[:3] + (Detector.GOS,)))
        d = designs[pt.design]
        if (
            detector != Detector.GOS
        ):  # the loop's baselines on one set of flights (each then read from its file)
            group = sorted(
                {
                    q.detector
                    for q in points
                    if q.detector != Detector.GOS
                    and (q.design, q.persistence, tuned_on(q.variant)) == key[:3]
                },
                key=values(Detector).index,
            )
            # the group's calibration: the GOS tuning flights', whichever detector of the group comes first
            gos_thr = thr_cache.get(key[:3] + (Detector.GOS,))
            cals = [_calibration_inputs(q, gos_thr).get("calibration") for q in group]
            _tune_baselines(
                spec,
                d,
                pt.design,
                pt.persistence,
                out,
                run,
                spec.variant_scenario(pt.variant),
                group,
                next((c for c in cals if c is not None), None),
            )
        thr_cache[key] = _thresholds_for(
            spec,
            d,
            pt.design,
            pt.persistence,
            out,
            run,
            spec.variant_scenario(pt.variant),
            detector,
            cal_cache[key].get("calibration"),
        )
        rule_cache[key] = _rule_inputs(d, thr_cache[key], spec) if detector == Detector.GOS else {}

    for pt in points:  # thresholds first (a bar over their flights), then a bar over the points
        thresholds_of(
            pt, pt.detector
        )  # every loop variant and detector gets its own (its own fault-free floor)
    return tuned


def point_label(pt: Point, sensors: Sequence[str]) -> str:
    """A grid point as the progress bar names it: ``bias x m=0.5`` (``none`` for a fault-free point)."""
    k = int(pt.fault_sensor)
    name = target_name(k, sensors)
    return f"{pt.fault_type} {name} m={pt.magnitude:g}" if k >= 0 else "fault-free"


def _plan_points(
    spec: SweepSpec,
    points: list[Point],
    designs: dict[str, Any],
    tuned: _Tuned,
    pts_dir: Path,
    run: Callable,
    prog: Progress,
    records: dict[str, dict],
    inputs: dict[str, PointInputs],
) -> tuple[dict[int, pd.DataFrame], list[Job], dict[str, list[int]], int]:
    """The finished points read back (checked against what they must be, filled into ``records``: point hash
    -> record) and a job for each point still to simulate (what every point is simulated with filled into
    ``inputs``: point hash -> :class:`PointInputs`).

    Returns ``(tables, jobs, same, skipped)``: grid index -> table of the finished points, the jobs, a pending
    point hash -> the other grid indices it fills (the same point twice in the grid), how many were read back.
    """
    tables: dict[int, pd.DataFrame] = {}
    skipped = 0
    jobs: list[Job] = []
    same: dict[str, list[int]] = {}  # a point hash already pending -> the other grid indices it fills
    for i, pt in enumerate(points):
        design = designs[pt.design]
        key = (pt.design, pt.persistence, pt.variant, pt.detector)
        scen = spec.variant_scenario(pt.variant)
        if (
            spec.fault and pt.fault_sensor >= 0
        ):  # the [fault] shape (duration, frequency, duty), for point_scenario
            scen = scen | {"fault": dict(spec.fault)}
        op = np.asarray(tuned.thresholds[key].values, float)
        thr = threshold_grid(op.size, op, scales=spec.scales, threshold_scale=pt.threshold_scale)
        cfg = {
            "layout": POINT_LAYOUT,
            "point": pt.key(),
            "n": spec.point_n(pt),
            "seed": spec.seed,
            "scenario": scen,
            "fault": spec.fault,
            "thresholds": thr,
            "window": spec.window,
            "rules": list(spec.rules),
            "after_end": spec.after_end,
            "dtype": spec.dtype,
            "design": getattr(design, "hash", pt.design),
            **hash_record(pt.detector),  # the CFAR windows (code defaults): other windows, other points
            **glr_hash_record(pt.detector),  # the GLR's window and onsets likewise
        }
        phash = config_hash(cfg)
        path = pts_dir / f"{phash}.parquet"
        records[phash] = _point_record(cfg, phash)
        inputs[phash] = PointInputs(
            pt,
            thr,
            scen,
            tuned.rules[key],
            _supervisor_inputs(scen, tuned.thresholds[key], spec) | tuned.calibration[key],
        )
        tab = _read_point(path, records[phash]) if path.exists() else None
        label = point_label(
            pt, fault_targets(design.sensors, getattr(design, "residuals", "") == Residuals.IMU)
        )
        if tab is not None:
            tables[i] = tab
            skipped += 1
            prog.update(1, computed=False, label=f"reused {label}")
            continue
        if phash in same:  # the same point twice in the grid: simulated once
            same[phash].append(i)
            continue
        same[phash] = []
        jobs.append(
            Job(
                key=phash,
                fn=compute_point,
                index=i,
                label=label,
                args=(
                    pt.design,
                    pt,
                    spec,
                    thr,
                    scen,
                    phash,
                    inputs[phash].rule_inputs,
                    run,
                    inputs[phash].runner_kw,
                ),
            )
        )
    # points that differ only in their detector: their flights simulated once for all of them
    return tables, group_jobs(jobs), same, skipped


def _run_points(
    eng: Any,
    jobs: list[Job],
    same: dict[str, list[int]],
    designs: dict[str, Any],
    tables: dict[int, pd.DataFrame],
    pts_dir: Path,
    prog: Progress,
    records: dict[str, dict],
) -> tuple[int, int, dict[str, float]]:
    """Run the jobs on the engine, writing each point as it arrives (into ``tables`` too; its file with its
    record, ``records[point hash]``, and checksum).

    Returns ``(ran, reused, compiled)``: points simulated, grid indices filled by a point simulated for
    another index, point hash -> seconds spent compiling.
    """
    ran = reused = 0
    rep = ambient()
    if jobs and eng.name != Engine.SERIAL:
        rep.say(f"points: {len(jobs)} on {eng.describe()} (each worker compiles the simulator once)")
    shared = {name: eng.share(designs[name]) for name in {j.args[0] for j in jobs}}  # sent once per worker
    jobs = [dataclasses.replace(j, args=(shared[j.args[0]],) + j.args[1:]) for j in jobs]
    # one worker's compile time counts once in the bar's rate; workers compile side by side
    share = 1.0 / max(getattr(eng, "workers", 1), 1)
    compiled: dict[str, float] = {}
    # the simulator's "compiling ..." line (serial engine), through any runner; no bar of its own
    with reporting(rep.replace(log=prog.wrap(rep.say), progress=False, bar=None)):
        for job, out in eng.results(jobs):
            for (key, index, label), (tab, compile_s) in (
                zip(job.members, out) if job.members else [((job.key, job.index, job.label), out)]
            ):
                compiled[key] = compile_s
                # as each point arrives: resume as before
                atomic_write_checked_table(pts_dir / f"{key}.parquet", tab, records[key])
                tables[index] = tab
                ran += 1
                for j in same[key]:
                    tables[j] = tab
                    reused += 1
                    prog.update(1, computed=False, label=f"finished {label} (same point)")
                # compile time not in the rate; the label names the point just finished, not one running
                prog.update(1, exclude=share * compile_s, label=f"finished {label}")
    return ran, reused, compiled


def _thresholds_table(thr_cache: dict[tuple[str, int, str, str], Thresholds]) -> dict:
    """The thresholds of every loop and detector, keyed ``design|p<persistence>[|variant][|detector]`` (JSON)."""
    return {
        f"{k[0]}|p{k[1]}"
        + (f"|{k[2]}" if k[2] != "default" else "")
        + (f"|{k[3]}" if k[3] != Detector.GOS else ""): {
            kk: (vv.tolist() if isinstance(vv, np.ndarray) else vv) for kk, vv in v.payload.items()
        }
        for k, v in thr_cache.items()
    }
