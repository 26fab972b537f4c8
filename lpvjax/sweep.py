"""Grid sweeps: spec parsing, resumable point runs, aggregation.

A spec (TOML, documented in ``docs/sweeps.md``) defines a grid over fault
magnitudes and optionally fault types, sensors, onsets, persistence,
disturbance levels, threshold scales and designs.  Every faulty grid point
gets a matching fault-free point (same design, persistence, disturbance,
thresholds and onset) for false alarms and ROC negatives: its flights are
split at the onset, so the negatives' peaks cover the positives' window.  Each point runs ``n``
realizations with the *same* seed (common random numbers: paired
comparisons across points, smoother curves) and is written atomically to
``OUT/points/<hash>.parquet``, the hash covering everything that shapes the
point (spec values, thresholds, design hash), so a re-run skips finished
points and a changed spec never reuses stale ones.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pandas as pd

from . import decisions as dec
from .errors import ConfigError
from .io import atomic_write_json, atomic_write_table, config_hash
from .mc import DEFAULT_SCALES, Point, fault_free_twin, simulate_point, threshold_grid

__all__ = ["SweepSpec", "load_spec", "parse_spec", "default_spec", "expand", "run_sweep", "SweepRun",
           "CELL_KEYS", "POINT_LAYOUT"]

#: Bump when the per-point table layout changes (invalidates stored points).
POINT_LAYOUT = 2
CELL_KEYS = ["design", "fault_type", "fault_sensor", "magnitude", "onset", "persistence", "disturbance",
             "threshold_scale"]

_NUM = (int, float)


def _is_num(v):
    return isinstance(v, _NUM) and not isinstance(v, bool)


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


# key -> (checker, description); tables listed in SCHEMA
_T = {
    "str": (lambda v: isinstance(v, str), "a string"),
    "int": (_is_int, "an integer"),
    "num": (_is_num, "a number"),
    "nums": (lambda v: isinstance(v, list) and all(_is_num(x) for x in v), "a list of numbers"),
    "ints": (lambda v: isinstance(v, list) and all(_is_int(x) for x in v), "a list of integers"),
    "strs": (lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v), "a list of strings"),
    "sensors": (lambda v: isinstance(v, list) and all(isinstance(x, str) or _is_int(x) for x in v),
                "a list of sensor names or 0-based indices"),
    "table": (lambda v: isinstance(v, dict), "a table"),
    "any": (lambda v: True, "a value"),
}
SCHEMA: dict[str, dict[str, str]] = {
    "sweep": {"name": "str", "description": "str", "n": "int", "seed": "int", "level": "num", "method": "str",
              "window": "num", "detection_target": "num"},
    "design": {"path": "str", "paths": "strs"},
    "thresholds": {"file": "str", "far": "num", "correction": "str", "tune_n": "int", "tune_seed": "int",
                   "validate_n": "int", "scales": "nums"},
    "scenario": {"horizon": "num", "dt": "num", "eval_start": "num", "state_feedback": "str", "description": "str",
                 "disturbance": "table", "reference": "table", "initial": "table", "saturation": "table"},
    "fault": {"frequency": "num", "duty": "num", "duration": "num"},
    "grid": {"magnitude": "nums", "fault_type": "strs", "sensor": "sensors", "onset": "nums",
             "persistence": "ints", "disturbance": "nums", "threshold_scale": "nums"},
}


@dataclasses.dataclass
class SweepSpec:
    """A parsed sweep specification (see ``docs/sweeps.md``)."""

    name: str = "sweep"
    description: str = ""
    n: int = 128
    seed: int = 0
    level: float = 0.95
    method: str = "wilson"
    window: float = 2.0
    detection_target: float = 0.95
    designs: tuple[str | None, ...] = (None,)
    threshold_file: str | None = None
    far: float = 0.01
    correction: str = "joint"
    tune_n: int | None = None
    tune_seed: int | None = None
    validate_n: int | None = None
    scales: tuple[float, ...] = DEFAULT_SCALES
    scenario: dict = dataclasses.field(default_factory=dict)
    fault: dict = dataclasses.field(default_factory=dict)
    grid: dict = dataclasses.field(default_factory=dict)
    source: str = "<built-in default>"
    text: str = ""

    def config(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("text")
        return d


def _lines(text: str) -> dict[tuple[str, str], int]:
    """(table, key) -> 1-based line of ``key = ...`` in TOML text (top-level keys: table "")."""
    out: dict[tuple[str, str], int] = {}
    table = ""
    for i, line in enumerate(text.splitlines(), 1):
        s = line.split("#", 1)[0].strip()
        m = re.match(r"^\[\s*([A-Za-z0-9_.\-]+)\s*\]$", s)
        if m:
            table = m.group(1)
            out.setdefault((table, ""), i)
            continue
        m = re.match(r"^([A-Za-z0-9_\-\"']+)\s*=", s)
        if m:
            out.setdefault((table, m.group(1).strip("\"'")), i)
    return out


def parse_spec(data: dict, text: str = "", source: str = "<spec>") -> SweepSpec:
    """Validate a spec dictionary; errors name the key and the file line.

    Raises
    ------
    ConfigError
        Unknown tables/keys, wrong types, empty grids, out-of-range values.
    """
    lines = _lines(text)

    def where(table: str, key: str = "") -> str:
        ln = lines.get((table, key)) or lines.get((table, ""))
        return f"{source}:{ln}" if ln else source

    def err(table: str, key: str, msg: str) -> ConfigError:
        name = f"[{table}] {key}" if key else f"[{table}]"
        return ConfigError(f"{where(table, key)}: {name}: {msg}")

    for t, v in data.items():
        if t not in SCHEMA:
            ln = lines.get(("", t)) or lines.get((t, ""))
            raise ConfigError(f"{source}:{ln or '?'}: unknown table or key {t!r}; allowed: {', '.join(SCHEMA)}")
        if not isinstance(v, dict):
            raise ConfigError(f"{where('', t)}: {t!r} must be a table [{t}]")
        for k, val in v.items():
            if k not in SCHEMA[t]:
                raise err(t, k, f"unknown key; allowed: {', '.join(SCHEMA[t])}")
            check, desc = _T[SCHEMA[t][k]]
            if not check(val):
                raise err(t, k, f"must be {desc}, got {val!r}")
    sw, de, th = data.get("sweep", {}), data.get("design", {}), data.get("thresholds", {})
    sc, fa, gr = data.get("scenario", {}), data.get("fault", {}), data.get("grid", {})
    spec = SweepSpec(source=source, text=text)
    for k in ("name", "description", "n", "seed", "level", "method", "window", "detection_target"):
        if k in sw:
            setattr(spec, k, sw[k])
    if spec.n < 1:
        raise err("sweep", "n", f"must be >= 1, got {spec.n}")
    for k in ("level", "detection_target"):
        if not 0 < float(getattr(spec, k)) < 1:
            raise err("sweep", k, f"must be in (0, 1), got {getattr(spec, k)}")
    if spec.method not in ("wilson", "clopper-pearson"):
        raise err("sweep", "method", f"use 'wilson' or 'clopper-pearson', got {spec.method!r}")
    if not (spec.window >= 0 and math.isfinite(spec.window)):
        raise err("sweep", "window", f"must be a finite number >= 0 s, got {spec.window}")
    if "path" in de and "paths" in de:
        raise err("design", "paths", "give either path or paths, not both")
    if "paths" in de:
        if not de["paths"]:
            raise err("design", "paths", "empty list: give at least one design folder")
        spec.designs = tuple(de["paths"])
    elif "path" in de:
        spec.designs = (de["path"],)
    if "file" in th:
        if "far" in th:
            raise err("thresholds", "far", "give either file (fixed thresholds) or far (tune), not both")
        spec.threshold_file = th["file"]
    if "far" in th:
        spec.far = float(th["far"])
        if not 0 < spec.far < 1:
            raise err("thresholds", "far", f"false-alarm target must be in (0, 1), got {th['far']}")
    if "correction" in th:
        if th["correction"] not in dec.CORRECTIONS:
            raise err("thresholds", "correction", f"use one of {', '.join(dec.CORRECTIONS)}, got {th['correction']!r}")
        spec.correction = th["correction"]
    for k in ("tune_n", "tune_seed", "validate_n"):
        if k in th:
            if k != "tune_seed" and th[k] < (0 if k == "validate_n" else 1):
                raise err("thresholds", k, f"must be >= {0 if k == 'validate_n' else 1}, got {th[k]}")
            setattr(spec, k, th[k])
    if "scales" in th:
        if not th["scales"] or any(s <= 0 for s in th["scales"]):
            raise err("thresholds", "scales", "must be a non-empty list of positive numbers")
        spec.scales = tuple(float(s) for s in th["scales"])
    spec.scenario = dict(sc)
    for k in ("frequency", "duty", "duration"):
        if k in fa and not (fa[k] > 0 and math.isfinite(fa[k])):
            raise err("fault", k, f"must be a finite number > 0, got {fa[k]}")
    spec.fault = dict(fa)
    if "magnitude" not in gr:
        raise err("grid", "magnitude", "missing: give the fault magnitudes, e.g. magnitude = [0.05, 0.1, 0.2]")
    for k, v in gr.items():
        if len(v) == 0:
            raise err("grid", k, "empty grid: give at least one value")
    if "persistence" in gr and any(x < 1 for x in gr["persistence"]):
        raise err("grid", "persistence", "values must be integers >= 1")
    if "threshold_scale" in gr and any(x <= 0 for x in gr["threshold_scale"]):
        raise err("grid", "threshold_scale", "values must be > 0")
    if "disturbance" in gr and any(x < 0 for x in gr["disturbance"]):
        raise err("grid", "disturbance", "amplitudes must be >= 0")
    if "fault_type" in gr:
        from .faults import FAULT_TYPES

        bad = [t for t in gr["fault_type"] if t not in FAULT_TYPES or t == "none"]
        if bad:
            raise err("grid", "fault_type", f"unknown fault type {bad[0]!r}; choose from "
                      f"{', '.join(t for t in FAULT_TYPES if t != 'none')}")
    onset = sc.get("eval_start", 10.0)
    if "onset" in gr:
        hz = sc.get("horizon", 60.0)
        bad = [o for o in gr["onset"] if not (onset <= o < hz)]
        if bad:
            raise err("grid", "onset", f"onset {bad[0]} s is outside [eval_start = {onset}, horizon = {hz})")
    spec.grid = dict(gr)
    return spec


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a TOML sweep spec."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"spec file {path} not found") from None
    except OSError as exc:
        raise ConfigError(f"spec file {path}: {' '.join(str(exc).split())}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {' '.join(str(exc).split())}") from None
    return parse_spec(data, text, str(path))


DEFAULT_SPEC_TEXT = """\
# Built-in default sweep (lpvjax sweep with no SPEC): bias faults on every sensor,
# a handful of magnitudes, 96 realizations per point, thresholds tuned to 1 % per flight.
[sweep]
name = "default"
description = "bias-fault detection and isolation vs magnitude, every sensor (built-in default)"
n = 96
seed = 0
window = 2.0
detection_target = 0.95

[thresholds]
far = 0.01
correction = "joint"
tune_n = 1000
validate_n = 1000

[scenario]
horizon = 40.0
eval_start = 10.0

[grid]
magnitude = [0.1, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5]  # m for x, y, z; rad for psi
fault_type = ["bias"]
onset = [20.0]
"""


def default_spec() -> SweepSpec:
    """The built-in default sweep (finishes in a few minutes on 2 cores)."""
    return parse_spec(tomllib.loads(DEFAULT_SPEC_TEXT), DEFAULT_SPEC_TEXT, "<built-in default>")


def _sensor_index(s, sensors: Sequence[str], spec: SweepSpec) -> int:
    if isinstance(s, str):
        if s not in sensors:
            raise ConfigError(f"{spec.source}: [grid] sensor: the design has no sensor {s!r} "
                              f"(sensors: {', '.join(sensors)})")
        return list(sensors).index(s)
    if not 0 <= s < len(sensors):
        raise ConfigError(f"{spec.source}: [grid] sensor: index {s} does not exist ({len(sensors)} sensors, 0-based)")
    return int(s)


def expand(spec: SweepSpec, sensors: Sequence[str], design_names: Sequence[str]) -> list[Point]:
    """All grid points (faulty ones, then one fault-free twin per variant, onset included)."""
    g = spec.grid
    sens = [_sensor_index(s, sensors, spec) for s in g.get("sensor", list(range(len(sensors))))]
    onset_default = float(spec.scenario.get("eval_start", 10.0)) + 10.0
    axes = dict(
        design=list(design_names),
        fault_type=list(g.get("fault_type", ["bias"])),
        fault_sensor=sens,
        magnitude=[float(m) for m in g["magnitude"]],
        onset=[float(o) for o in g.get("onset", [onset_default])],
        persistence=[int(k) for k in g.get("persistence", [1])],
        disturbance=[float(d) for d in g["disturbance"]] if "disturbance" in g else [None],
        threshold_scale=[float(s) for s in g.get("threshold_scale", [1.0])],
    )
    pts = [Point(**dict(zip(axes, combo))) for combo in itertools.product(*axes.values())]
    free = []
    for p in pts:
        f = fault_free_twin(p)
        if f not in free:
            free.append(f)
    return pts + free


# ------------------------------------------------------------------ running


@dataclasses.dataclass
class SweepRun:
    """What a sweep produced (tables in memory; files under ``out``)."""

    out: Path
    spec: SweepSpec
    decided: pd.DataFrame
    metrics: pd.DataFrame
    thresholds: dict
    designs: dict
    ran: int
    skipped: int
    wall_seconds: float
    files: list[Path]


class _Progress:
    def __init__(self, total: int, enabled: bool, stream=None):
        self.total, self.done, self.enabled = total, 0, enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.ran = 0

    def step(self, label: str, ran: bool) -> None:
        self.done += 1
        self.ran += int(ran)
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = el / self.ran if self.ran else 0.0
        eta = rate * (self.total - self.done)
        w = 24
        fill = int(w * self.done / max(self.total, 1))
        self.stream.write(f"\r[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} points"
                          f"  {el:5.0f} s  eta {eta:4.0f} s  {label[:40]:<40}")
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def _resolve_design(path: str | None, out: Path, log) -> tuple[str, Any]:
    from .design import DesignConfig, load_design, synthesize

    if path is not None:
        return str(path), load_design(path)
    for cand in (Path("design"), out / "design"):
        if (cand / "design.npz").exists():
            log(f"design: using {cand}")
            return "default", load_design(cand)
    log(f"design: none given; synthesizing the default design into {out / 'design'} (once)")
    d = synthesize(DesignConfig(), log=lambda s: log("  " + s))
    d.save(out / "design")
    return "default", load_design(out / "design")


def _point_table(res: Any, point: Point, design: Any, thr: np.ndarray, spec: SweepSpec, phash: str) -> pd.DataFrame:
    d = dec.decide(res, 0, incidence=design.arrays["incidence"], window=spec.window)
    s_pre, s_post = dec.scores(res.table, thr[:, 0])
    d["score_pre"] = s_pre
    d["score_post"] = s_post
    pre = np.isfinite(np.asarray(res.alarms["first_alarm_pre"])).any(axis=1)   # (N, J)
    post = np.isfinite(np.asarray(res.alarms["first_alarm_post"])).any(axis=1)
    ok = (d["status"] == "ok").to_numpy()
    faulty = d["fault_sensor"].to_numpy() >= 0
    split = ~faulty & np.isfinite(d["onset"].to_numpy(float))  # a fault-free twin split at the onset
    for j in range(pre.shape[1]):
        # false alarm: [eval_start, onset) for faulty flights, the whole [eval_start, T] for fault-free ones
        d[f"fa_c{j}"] = (pre[:, j] | (post[:, j] & split)) & ok
        d[f"det_c{j}"] = post[:, j] & ok & faulty
        d[f"post_c{j}"] = post[:, j] & ok  # any alarm in [onset, T] (fault-free: the ROC negatives)
    meta = getattr(res, "meta", {}) or {}
    for k, v in point.key().items():
        d[k] = v
    d["point_hash"] = phash
    d["eval_start"] = float(meta.get("eval_start", spec.scenario.get("eval_start", math.nan)))
    d["horizon"] = float(meta.get("horizon", spec.scenario.get("horizon", math.nan)))
    d["realizations_per_s"] = float(meta.get("realizations_per_s", math.nan))
    return d


def _thresholds_for(spec: SweepSpec, design: Any, dname: str, persistence: int, out: Path, runner, log) -> dict:
    from .tune import load_thresholds, tune

    if spec.threshold_file is not None:
        return load_thresholds(spec.threshold_file, design)
    p = int(np.asarray(design.arrays["incidence"]).shape[0])
    need = dec.required_runs(spec.far, p, spec.correction)
    n = spec.tune_n if spec.tune_n is not None else 2 * need
    tseed = spec.tune_seed if spec.tune_seed is not None else spec.seed + 1_000_003  # disjoint from evaluation seed
    cfg = {"far": spec.far, "correction": spec.correction, "n": n, "seed": tseed, "persistence": persistence,
           "validate_n": spec.validate_n, "scenario": spec.scenario, "design": getattr(design, "hash", dname)}
    path = out / "thresholds" / f"{config_hash(cfg)}.json"
    if path.exists():
        return load_thresholds(path, design)
    log(f"tune: {dname}, persistence {persistence}: {n} fault-free flights for FAR {spec.far:g} ({spec.correction})")
    payload = tune(design, n, tseed, spec.far, persistence, spec.correction, validate_n=spec.validate_n,
                   validate_seed=tseed + 1, scenario=spec.scenario, level=spec.level, runner=runner)
    atomic_write_json(path, payload)
    return load_thresholds(path, design)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    runner: Callable | None = None,
    designs: dict[str, Any] | None = None,
    progress: bool = True,
    report: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepRun:
    """Run (or resume) a sweep and write its outputs.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        Output folder; ``points/`` holds finished points.
    runner : callable, optional
        Replaces :func:`lpvjax.mc.simulate_point` (tests).
    designs : dict, optional
        Name -> Design, replacing the spec's design paths (tests).
    progress : bool
        Progress bar on stderr.
    report : bool
        Write results.parquet, summary.csv, figures and report.md.

    Returns
    -------
    SweepRun
    """
    say = log or (lambda s: print(s, file=sys.stderr))
    run = runner or simulate_point
    out = Path(out)
    t0 = time.perf_counter()
    if designs is None:
        designs = dict(_resolve_design(p, out, say) for p in spec.designs)
    sensors = None
    for name, d in designs.items():
        s = list(d.sensors)
        if sensors is not None and s != sensors:
            raise ConfigError(f"[design] paths: designs have different sensors ({sensors} vs {s})")
        sensors = s
    points = expand(spec, sensors, list(designs))
    pts_dir = out / "points"
    thr_cache: dict[tuple[str, int], dict] = {}
    prog = _Progress(len(points), progress)
    tables, ran, skipped = [], 0, 0
    for pt in points:
        design = designs[pt.design]
        key = (pt.design, pt.persistence)
        if key not in thr_cache:
            thr_cache[key] = _thresholds_for(spec, design, pt.design, pt.persistence, out, run, say)
        thr = threshold_grid(thr_cache[key]["thresholds"], spec.scales, pt.threshold_scale)
        cfg = {"layout": POINT_LAYOUT, "point": pt.key(), "n": spec.n, "seed": spec.seed,
               "scenario": spec.scenario, "fault": spec.fault, "thresholds": thr, "window": spec.window,
               "design": getattr(design, "hash", pt.design)}
        phash = config_hash(cfg)
        path = pts_dir / f"{phash}.parquet"
        if path.exists():
            tables.append(pd.read_parquet(path))
            skipped += 1
            prog.step(f"{pt.fault_type} s{pt.fault_sensor} m={pt.magnitude:g} (done)", False)
            continue
        res = run(design, pt, spec.n, spec.seed, thr, spec.scenario)
        tab = _point_table(res, pt, design, thr, spec, phash)
        atomic_write_table(path, tab)
        tables.append(tab)
        ran += 1
        prog.step(f"{pt.fault_type} s{pt.fault_sensor} m={pt.magnitude:g}", True)
    decided = pd.concat(tables, ignore_index=True)
    thresholds = {f"{k[0]}|p{k[1]}": {kk: (vv.tolist() if isinstance(vv, np.ndarray) else vv)
                                      for kk, vv in v.items()} for k, v in thr_cache.items()}
    from .metrics import cell_metrics

    metrics = cell_metrics(decided, by=CELL_KEYS, level=spec.level, method=spec.method, seed=spec.seed)
    result = SweepRun(out, spec, decided, metrics, thresholds, designs, ran, skipped,
                      time.perf_counter() - t0, [])
    if report:
        from .report import write_sweep_outputs

        result.files = write_sweep_outputs(result, sensors)
    result.wall_seconds = time.perf_counter() - t0
    return result
