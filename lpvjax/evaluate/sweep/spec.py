"""Sweep specifications: the TOML format (``docs/sweeps.md``), its validation, and the grid of points.

A spec defines a grid over fault magnitudes and optionally fault types, sensors, onsets, persistence,
disturbance levels, threshold scales and designs.  Every faulty grid point gets a matching fault-free
twin (same design, persistence, disturbance, thresholds), split at the same onset, for false alarms and
ROC negatives.  Errors name the key and the file line.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import sys
import tomllib
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...checks import check_count
from ...choices import (
    DECISION_RULE,
    DECISION_WINDOW,
    Correction,
    Detector,
    Dtype,
    FaultType,
    Reconfigure,
    Rule,
    values,
)
from ...errors import ConfigError
from ...io import config_hash, read_config_text
from ...sim import DEFAULT_SCALES, FAULT_TYPES
from ...sim.faults import onset_step, target_index
from ..decisions.points import SWEEP_DTYPE, Point, fault_free, fault_free_twin, point_scenario
from ..decisions.rules import RULES
from ..decisions.thresholds import CORRECTIONS
from .default_text import DEFAULT_SPEC_TEXT
from .designs import NamedDesign, parse_designs
from .spec_checks import (
    check_counts_and_seeds,
    check_distinct,
    check_fault_grid,
    check_name,
    check_scenario_times,
)

__all__ = [
    "SweepSpec",
    "load_spec",
    "parse_spec",
    "default_spec",
    "expand",
    "POINT_LAYOUT",
    "DEFAULT_SPEC_TEXT",
]

#: Bump when the per-point table layout or a hashed configuration changes (invalidates stored points; a sweep
#: folder of another layout is refused with "made by an older version of lpvjax; re-run with --force").
POINT_LAYOUT = 7

_NUM = (int, float)


def _is_num(v):
    return isinstance(v, _NUM) and not isinstance(v, bool)


def _non_finite(v) -> bool:
    """A number (or a list holding one) that is TOML's ``nan`` or ``inf``."""
    return any(_is_num(x) and not math.isfinite(x) for x in (v if isinstance(v, list) else [v]))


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
    "sensors": (
        lambda v: isinstance(v, list) and all(isinstance(x, str) or _is_int(x) for x in v),
        "a list of sensor names or 0-based indices",
    ),
    "table": (lambda v: isinstance(v, dict), "a table"),
    "preset": (lambda v: isinstance(v, (str, dict)), "a preset name or a table"),
    "any": (lambda v: True, "a value"),
}
SCHEMA: dict[str, dict[str, str]] = {
    "sweep": {
        "name": "str",
        "description": "str",
        "n": "int",
        "seed": "int",
        "level": "num",
        "method": "str",
        "window": "num",
        "detection_target": "num",
        "rules": "strs",
        "after_end": "num",
        "design_cache": "str",
        "fault_free_n": "int",
    },
    "design": {"path": "str", "paths": "strs"},
    "thresholds": {
        "file": "str",
        "far": "num",
        "correction": "str",
        "confidence": "num",
        "tune_n": "int",
        "tune_seed": "int",
        "validate_n": "int",
        "scales": "nums",
        "tune_variant": "str",
    },
    "scenario": {
        "horizon": "num",
        "dt": "num",
        "eval_start": "num",
        "state_feedback": "str",
        "description": "str",
        "input_rotation": "str",
        "estimate_init": "str",
        "integrator_init": "str",
        "reconfigure": "str",
        "disturbance": "table",
        "reference": "table",
        "initial": "table",
        "saturation": "table",
        "plant": "table",
        "imu": "table",
        "gnss": "preset",  # the sensor blocks' tables (docs/sensors.md)
        "compass": "preset",
        "barometer": "table",
    },
    "variants": {},  # name -> table of scenario keys (loop variants, e.g. for an attribution study)
    "designs": {},  # name -> table of DesignConfig overrides (lpvjax.evaluate.sweep.designs)
    "fault": {"frequency": "num", "duty": "num", "duration": "num"},
    "grid": {
        "magnitude": "nums",
        "magnitude_by_type": "table",
        "fault_type": "strs",
        "sensor": "sensors",
        "onset": "nums",
        "persistence": "ints",
        "disturbance": "nums",
        "threshold_scale": "nums",
        "variant": "strs",
        "detector": "strs",
    },
}


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep specification (see ``docs/sweeps.md``)."""

    name: str = "sweep"
    description: str = ""
    n: int = 128
    seed: int = 0
    level: float = 0.95
    method: str = "wilson"
    window: float = DECISION_WINDOW
    rules: tuple[str, ...] = (DECISION_RULE, Rule.EARLIEST, Rule.WINDOW)
    detection_target: float = 0.95
    after_end: float = 0.0
    fault_free_n: int | None = None
    designs: tuple[str | None, ...] = (None,)
    #: ``[designs.<name>]`` tables (the design axis made from configs); ``designs`` then holds their names.
    named_designs: tuple[NamedDesign, ...] = ()
    design_cache: str | None = None  # cache folder of the synthesized named designs (default OUT/designs)
    threshold_file: str | None = None
    far: float = 0.01
    correction: str = Correction.JOINT
    confidence: float | None = None
    tune_n: int | None = None
    tune_seed: int | None = None
    validate_n: int | None = None
    #: Tune every variant's thresholds on this variant's loop (e.g. the nominal plant), so that a variant's
    #: false-alarm rate shows what its mismatch does to thresholds tuned elsewhere; ``None``: each its own.
    tune_variant: str | None = None
    scales: tuple[float, ...] = DEFAULT_SCALES
    scenario: dict = dataclasses.field(default_factory=dict)
    fault: dict = dataclasses.field(default_factory=dict)
    grid: dict = dataclasses.field(default_factory=dict)
    variants: dict = dataclasses.field(default_factory=dict)
    source: str = "<built-in default>"
    text: str = ""
    dtype: str = SWEEP_DTYPE  # precision of the points' and the tuning's simulations (--dtype)

    def config(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("text")
        return d

    def point_n(self, point: Point) -> int:
        """Realizations of a point: ``fault_free_n`` for fault-free ones when given, else ``n`` (same first n)."""
        return self.fault_free_n if (self.fault_free_n and point.fault_sensor < 0) else self.n

    def config_hash(self) -> str:
        """The hash of what the sweep computes (its configuration without the file it was read from): a sweep
        folder's report is of one spec (``manifest.json``), replaced by another only with ``--force``."""
        return config_hash({k: v for k, v in self.config().items() if k != "source"})

    def variant_scenario(self, variant: str) -> dict:
        """The base scenario options of a loop variant (``"default"``: ``[scenario]`` alone)."""
        over = self.variants.get(variant, {})
        out = dict(self.scenario)
        for k, v in over.items():
            base = out.get(k, {})
            if isinstance(
                base, str
            ):  # a preset name (gnss = "ublox_m8"): the variant's table overrides its figures
                base = {"preset": base}
            out[k] = (dict(base) | v) if isinstance(v, dict) else v
        return out

    def with_overrides(
        self,
        *,
        design: str | None = None,
        thresholds: str | None = None,
        n: int | None = None,
        dtype: str | None = None,
    ) -> SweepSpec:
        """A copy with the CLI's overrides (``--design``, ``--thresholds``, ``--n``, ``--dtype``), validated."""
        changes: dict[str, Any] = {}
        if dtype not in (None, *values(Dtype)):
            raise ConfigError(f"--dtype must be float64 or float32, got {dtype!r}")
        if dtype is not None:
            changes["dtype"] = dtype
        if design is not None:  # one design folder replaces [design] and [designs]
            changes["designs"] = (str(design),)
            changes["named_designs"] = ()
        if thresholds is not None:
            changes["threshold_file"] = str(thresholds)
        if n is not None:
            changes["n"] = check_count(n, "--n")
        return dataclasses.replace(self, **changes)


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


@dataclasses.dataclass(frozen=True)
class _Locator:
    """Where a key of the spec is written (``file:line``), for error messages that name it."""

    lines: dict[tuple[str, str], int]
    source: str

    def where(self, table: str, key: str = "") -> str:
        """``source:line`` of ``[table] key`` (of the table when the key has no line of its own)."""
        ln = self.lines.get((table, key)) or self.lines.get((table, ""))
        return f"{self.source}:{ln}" if ln else self.source

    def err(self, table: str, key: str, msg: str) -> ConfigError:
        """The error for ``[table] key``, with its line."""
        name = f"[{table}] {key}" if key else f"[{table}]"
        return ConfigError(f"{self.where(table, key)}: {name}: {msg}")

    def dwhere(self, table: str, key: str = "") -> str:
        """``source:line`` in ``[designs.<name>]`` tables or inline tables under ``[designs]``."""
        lines = self.lines
        name = table.split(".")[1] if table.count(".") >= 1 else ""
        ln = (
            lines.get((table, key))
            or lines.get((table, ""))
            or lines.get(("designs", name))
            or lines.get(("designs", ""))
            or lines.get(("", "designs"))
        )
        return f"{self.source}:{ln}" if ln else self.source


def parse_spec(data: dict, text: str = "", source: str = "<spec>") -> SweepSpec:
    """Validate a spec dictionary; errors name the key and the file line.

    Raises
    ------
    ConfigError
        Unknown tables/keys, wrong types, empty grids, out-of-range values.
    """
    loc = _Locator(_lines(text), source)
    named = _check_tables(data, loc)
    sw, de, th = data.get("sweep", {}), data.get("design", {}), data.get("thresholds", {})
    sc, fa, gr = data.get("scenario", {}), data.get("fault", {}), data.get("grid", {})
    check_counts_and_seeds(sw, th, loc.err)
    check_name(sw, loc.err)
    kw = _sweep_options(sw, loc)
    kw |= _design_options(de, sw, named, loc)
    kw |= _threshold_options(th, loc)
    kw["scenario"] = dict(sc)
    _check_fault(fa, loc)
    kw["fault"] = dict(fa)
    check_scenario_times(sc, loc.err)
    _check_grid(gr, sc, loc)
    check_distinct(gr, loc.err)
    check_fault_grid(gr, fa, loc.err)
    kw |= _variant_options(data, gr, th, loc)
    kw["grid"] = dict(gr)
    spec = SweepSpec(**kw, source=source, text=text)
    _check_scenarios(spec, loc)
    return spec


def _check_scenarios(spec: SweepSpec, loc: _Locator) -> None:
    """The scenario of every variant the sweep flies (the grid's and the tuning's) is one the simulator takes:
    its values (``reconfigure``, ``state_feedback``, the ``imu``, ``disturbance`` and ``plant`` tables, ...)
    are checked now, with the line of the key at fault, instead of when the first point or the tuning builds
    it."""
    tuned_on = [spec.tune_variant] if spec.tune_variant is not None else []
    used = dict.fromkeys([*spec.grid.get("variant", ["default"]), *tuned_on])
    for v in used:
        try:
            sc = point_scenario(fault_free(Point(variant=v)), spec.variant_scenario(v))
        except ConfigError as exc:
            msg = " ".join(str(exc).split())
            m = re.match(r"scenario((?:\.[A-Za-z0-9_]+)+)", msg)
            parts = m.group(1).split(".")[1:] if m else []
            variant = v != "default" and bool(parts) and parts[0] in spec.variants.get(v, {})
            ln = _key_line(loc.lines, f"variants.{v}" if variant else "scenario", parts)
            what = f"[variants.{v}]: " if variant else ""  # the message names scenario.<key>
            where = f"{loc.source}:{ln}" if ln else loc.source
            raise ConfigError(f"{where}: {what}{msg}") from None
        n_eval = sc.n_steps - int(onset_step(sc.eval_start, sc.dt, sc.n_steps))  # as the simulator counts
        longest = max((int(k) for k in spec.grid.get("persistence", [1])), default=1)
        if longest > n_eval:
            raise loc.err(
                "grid",
                "persistence",
                f"{longest} exceeds the {n_eval} samples evaluated{'' if v == 'default' else f' in variant {v}'} "
                f"(eval_start {sc.eval_start:g} s to horizon {sc.horizon:g} s at dt {sc.dt:g} s): no alarm "
                "could be raised",
            )


def _key_line(lines: dict[tuple[str, str], int], table: str, parts: list[str]) -> int | None:
    """The line of the key ``table.parts[0].parts[1]...``, written as a key of a (sub-)table or as a table of
    its own; else of the deepest table above it that is written."""
    for k in range(len(parts), 0, -1):
        head, key = ".".join([table, *parts[: k - 1]]), parts[k - 1]
        ln = lines.get((head, key)) or lines.get((f"{head}.{key}", ""))
        if ln:
            return ln
    up, _, name = table.rpartition(".")
    return lines.get((table, "")) or lines.get((up, name))


def _check_tables(data: dict, loc: _Locator) -> tuple[NamedDesign, ...]:
    """Every table and key known and of its type; the ``[designs]`` tables parsed (returned)."""
    source, lines, where, err = loc.source, loc.lines, loc.where, loc.err
    named: tuple[NamedDesign, ...] = ()
    for t, v in data.items():
        if t == "designs":
            named = parse_designs(v, loc.dwhere)
            continue
        if t == "variants":
            if not isinstance(v, dict):
                raise ConfigError(f"{where('', t)}: 'variants' must be a table [variants]")
            for name, over in v.items():
                if name == "default" or not isinstance(over, dict):
                    raise err(
                        "variants", name, "a variant is a table of scenario keys (and not named 'default')"
                    )
                for k, val in over.items():
                    if k not in SCHEMA["scenario"]:
                        raise err(
                            "variants",
                            name,
                            f"unknown scenario key {k!r}; allowed: {', '.join(SCHEMA['scenario'])}",
                        )
                    check, desc = _T[SCHEMA["scenario"][k]]
                    if not check(val):
                        raise err("variants", name, f"{k} must be {desc}, got {val!r}")
            continue
        if t not in SCHEMA:
            ln = lines.get(("", t)) or lines.get((t, ""))
            raise ConfigError(
                f"{source}:{ln or '?'}: unknown table or key {t!r}; allowed: {', '.join(SCHEMA)}"
            )
        if not isinstance(v, dict):
            raise ConfigError(f"{where('', t)}: {t!r} must be a table [{t}]")
        for k, val in v.items():
            if k not in SCHEMA[t]:
                raise err(t, k, f"unknown key; allowed: {', '.join(SCHEMA[t])}")
            check, desc = _T[SCHEMA[t][k]]
            if not check(val):
                raise err(t, k, f"must be {desc}, got {val!r}")
            if SCHEMA[t][k] in ("num", "nums") and _non_finite(val):
                raise err(t, k, f"nan and inf are not allowed: give finite numbers, got {val!r}")
    return named


def _sweep_options(sw: dict, loc: _Locator) -> dict[str, Any]:
    """The ``[sweep]`` keys, checked: rules, name, size, seed, level, method, decision window."""
    err = loc.err
    kw: dict[str, Any] = {}
    if "rules" in sw:
        bad = [r for r in sw["rules"] if r not in RULES]
        if not sw["rules"] or bad or len(set(sw["rules"])) != len(sw["rules"]):
            raise err(
                "sweep",
                "rules",
                f"a non-empty list of distinct rules from {', '.join(RULES)}, got {sw['rules']!r}",
            )
        kw["rules"] = tuple(sw["rules"])
    for k in (
        "name",
        "description",
        "n",
        "seed",
        "level",
        "method",
        "window",
        "detection_target",
        "after_end",
        "design_cache",
        "fault_free_n",
    ):
        if k in sw:
            kw[k] = sw[k]
    for k in ("n", "fault_free_n"):
        if kw.get(k, 1) < 1:
            raise err("sweep", k, f"must be >= 1, got {kw[k]}")
    if kw.get("fault_free_n", math.inf) < kw.get("n", SweepSpec.n):  # valid, but rarely what is meant
        warnings.warn(
            f"{loc.where('sweep', 'fault_free_n')}: [sweep] fault_free_n = {kw['fault_free_n']} is below n = "
            f"{kw.get('n', SweepSpec.n)}: the fault-free points fly fewer flights than the faulty ones, so their "
            "false-alarm rates are the less certain (fault_free_n is there to fly more)",
            stacklevel=4,
        )
    if "detection_target" in kw and not 0 < float(kw["detection_target"]) < 1:
        raise err("sweep", "detection_target", f"must be in (0, 1), got {kw['detection_target']}")
    if "level" in kw and not 0.5 < float(kw["level"]) < 1:
        raise err(
            "sweep",
            "level",
            f"must be in (0.5, 1) (the claims' one-sided bounds are at this level), got {kw['level']}",
        )
    if kw.get("method", "wilson") not in ("wilson", "clopper-pearson"):
        raise err("sweep", "method", f"use 'wilson' or 'clopper-pearson', got {kw['method']!r}")
    if "window" in kw and not (kw["window"] >= 0 and math.isfinite(kw["window"])):
        raise err("sweep", "window", f"must be a finite number >= 0 s, got {kw['window']}")
    if "after_end" in kw and not (kw["after_end"] >= 0 and math.isfinite(kw["after_end"])):
        raise err("sweep", "after_end", f"must be a finite number >= 0 s, got {kw['after_end']}")
    return kw


def _design_options(de: dict, sw: dict, named: tuple[NamedDesign, ...], loc: _Locator) -> dict[str, Any]:
    """The designs: ``[designs.<name>]`` tables or ``[design]`` folders, not both."""
    err = loc.err
    kw: dict[str, Any] = {}
    if named:
        if de:
            raise err(
                "design",
                next(iter(de)),
                "give either [design] (design folders) or [designs.<name>] tables, "
                'not both; a folder can be a named design too: [designs.<name>] path = "folder"',
            )
        kw["named_designs"] = named
        kw["designs"] = tuple(d.name for d in named)
    if "design_cache" in sw and not named:
        raise err(
            "sweep",
            "design_cache",
            "applies to [designs.<name>] tables (designs made from a config); the spec has none",
        )
    if "path" in de and "paths" in de:
        raise err("design", "paths", "give either path or paths, not both")
    if "paths" in de:
        if not de["paths"]:
            raise err("design", "paths", "empty list: give at least one design folder")
        kw["designs"] = tuple(de["paths"])
    elif "path" in de:
        kw["designs"] = (de["path"],)
    return kw


def _threshold_options(th: dict, loc: _Locator) -> dict[str, Any]:
    """The ``[thresholds]`` keys, checked: a file (fixed thresholds) or a tuning (far, correction, flights)."""
    err = loc.err
    kw: dict[str, Any] = {}
    if "file" in th:
        if "far" in th:
            raise err("thresholds", "far", "give either file (fixed thresholds) or far (tune), not both")
        kw["threshold_file"] = th["file"]
    if "far" in th:
        kw["far"] = float(th["far"])
        if not 0 < kw["far"] < 1:
            raise err("thresholds", "far", f"false-alarm target must be in (0, 1), got {th['far']}")
    if "correction" in th:
        if th["correction"] not in CORRECTIONS:
            raise err(
                "thresholds", "correction", f"use one of {', '.join(CORRECTIONS)}, got {th['correction']!r}"
            )
        kw["correction"] = th["correction"]
    if "confidence" in th:
        if "file" in th:
            raise err("thresholds", "confidence", "applies to tuning (far), not to fixed thresholds (file)")
        if not 0 < float(th["confidence"]) < 1:
            raise err("thresholds", "confidence", f"must be in (0, 1), e.g. 0.95, got {th['confidence']}")
        kw["confidence"] = float(th["confidence"])
    for k in ("tune_n", "tune_seed", "validate_n"):
        if k in th:
            if k != "tune_seed" and th[k] < (0 if k == "validate_n" else 1):
                raise err("thresholds", k, f"must be >= {0 if k == 'validate_n' else 1}, got {th[k]}")
            kw[k] = th[k]
    if "scales" in th:
        if not th["scales"] or any(s <= 0 for s in th["scales"]):
            raise err("thresholds", "scales", "must be a non-empty list of positive numbers")
        kw["scales"] = tuple(float(s) for s in th["scales"])
    return kw


def _check_fault(fa: dict, loc: _Locator) -> None:
    """The ``[fault]`` shape parameters are finite and positive."""
    for k in ("frequency", "duty", "duration"):
        if k in fa and not (fa[k] > 0 and math.isfinite(fa[k])):
            raise loc.err("fault", k, f"must be a finite number > 0, got {fa[k]}")


def _check_grid(gr: dict, sc: dict, loc: _Locator) -> None:
    """The ``[grid]`` axes: magnitudes given, no empty axis, values in range, onsets inside the flight."""
    err = loc.err
    if "magnitude" not in gr:
        raise err(
            "grid", "magnitude", "missing: give the fault magnitudes, e.g. magnitude = [0.05, 0.1, 0.2]"
        )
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
        bad = [t for t in gr["fault_type"] if t not in FAULT_TYPES or t == FaultType.NONE]
        if bad:
            raise err(
                "grid",
                "fault_type",
                f"unknown fault type {bad[0]!r}; choose from "
                f"{', '.join(t for t in FAULT_TYPES if t != FaultType.NONE)}",
            )
    if "detector" in gr:
        bad = [t for t in gr["detector"] if t not in values(Detector)]
        if bad:
            raise err(
                "grid", "detector", f"unknown detector {bad[0]!r}; choose from {', '.join(values(Detector))}"
            )
        if Detector.GOS not in gr["detector"]:
            raise err(
                "grid",
                "detector",
                "the baselines are calibrated on the GOS tuning flights and compared "
                'with the GOS: include "gos"',
            )
    onset = sc.get("eval_start", 10.0)
    if "onset" in gr:
        hz = sc.get("horizon", 60.0)
        bad = [o for o in gr["onset"] if not (onset <= o < hz)]
        if bad:
            raise err("grid", "onset", f"onset {bad[0]} s is outside [eval_start = {onset}, horizon = {hz})")
        if onset in gr["onset"]:
            raise err(
                "grid",
                "onset",
                f"onset {onset} s is eval_start: the fault-free twins would have no pre-onset window (no "
                "false-alarm rate), and every alarm of a faulty flight, a start-up transient's too, would count "
                "as a detection; give onsets after eval_start",
            )


def _variant_options(data: dict, gr: dict, th: dict, loc: _Locator) -> dict[str, Any]:
    """The loop variants, the grid's variant axis and the variant the thresholds are tuned on, checked."""
    err = loc.err
    kw: dict[str, Any] = {"variants": {k: dict(v) for k, v in data.get("variants", {}).items()}}
    if "variant" in gr:
        unknown = [x for x in gr["variant"] if x != "default" and x not in kw["variants"]]
        if unknown:
            raise err(
                "grid",
                "variant",
                f"variant {unknown[0]!r} is not defined in [variants] (defined: "
                f"{', '.join(['default', *kw['variants']])})",
            )
    if "tune_variant" in th:
        if "file" in th:
            raise err("thresholds", "tune_variant", "applies to tuning (far), not to fixed thresholds (file)")
        if th["tune_variant"] != "default" and th["tune_variant"] not in kw["variants"]:
            raise err(
                "thresholds",
                "tune_variant",
                f"variant {th['tune_variant']!r} is not defined in [variants] "
                f"(defined: {', '.join(['default', *kw['variants']])})",
            )
        kw["tune_variant"] = th["tune_variant"]
    return kw


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a TOML sweep spec (``"-"``: from standard input, named ``<stdin>``)."""
    stdin = str(path) == "-"
    path = Path("<stdin>") if stdin else Path(path)
    try:
        text = read_config_text(path, "spec file", stream=sys.stdin.buffer if stdin else None)
    except FileNotFoundError:
        raise ConfigError(f"spec file {path} not found") from None
    except OSError as exc:
        raise ConfigError(f"spec file {path}: {' '.join(str(exc).split())}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {' '.join(str(exc).split())}") from None
    return parse_spec(data, text, str(path))


def default_spec() -> SweepSpec:
    """The built-in default sweep (finishes in a few minutes on 2 cores)."""
    return parse_spec(tomllib.loads(DEFAULT_SPEC_TEXT), DEFAULT_SPEC_TEXT, "<built-in default>")


def expand(
    spec: SweepSpec, sensors: Sequence[str], design_names: Sequence[str], targets: Sequence[str] | None = None
) -> list[Point]:
    """All grid points (faulty ones, then one fault-free twin per variant, onset included).  ``[grid] sensor``
    names fault ``targets`` (:func:`lpvjax.sim.faults.fault_targets`; default: the ``sensors``, which are the
    default of the axis)."""
    g = spec.grid
    targets = list(sensors) if targets is None else list(targets)
    sens = [
        target_index(s, targets, f"{spec.source}: [grid] sensor")
        for s in g.get("sensor", list(range(len(sensors))))
    ]
    onset_default = float(spec.scenario.get("eval_start", 10.0)) + 10.0
    axes: dict[str, Any] = dict(  # Point's fields in order, each a list of values (magnitude: by type)
        design=list(design_names),
        fault_type=list(g.get("fault_type", [FaultType.BIAS])),
        fault_sensor=sens,
        magnitude=None,  # the fault type's: [grid] magnitude_by_type, else magnitude
        onset=[float(o) for o in g.get("onset", [onset_default])],
        persistence=[int(k) for k in g.get("persistence", [1])],
        disturbance=[float(d) for d in g["disturbance"]] if "disturbance" in g else [None],
        threshold_scale=[float(s) for s in g.get("threshold_scale", [1.0])],
        variant=list(g.get("variant", ["default"])),
        detector=list(g.get("detector", [Detector.GOS.value])),
    )
    by_type = g.get("magnitude_by_type", {})
    head, tail = list(axes.values())[:3], list(axes.values())[4:]
    pts = [
        Point(dn, ft, k, m, *r)
        for dn, ft, k in itertools.product(*head)
        for m in [float(x) for x in by_type.get(ft, g["magnitude"])]
        for r in itertools.product(*tail)
    ]
    # a baseline detector is not run in a loop that reconfigures (the supervisor isolates with the GOS residuals)
    pts = [
        p
        for p in pts
        if p.detector == Detector.GOS
        or spec.variant_scenario(p.variant).get("reconfigure", Reconfigure.OFF) == Reconfigure.OFF
    ]
    free = []
    for p in pts:
        f = fault_free_twin(p)
        if f not in free:
            free.append(f)
    return pts + free


# ------------------------------------------------------------------ running
