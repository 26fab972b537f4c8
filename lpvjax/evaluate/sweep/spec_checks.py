"""Checks of a sweep spec that need more than one key: bounds of counts and seeds, the name, and the fault
types of the grid against their magnitudes and the ``[fault]`` table.

Each raises, at parse time, the one-line :class:`~lpvjax.errors.ConfigError` of ``err(table, key, message)``
(the spec's locator: ``file:line: [table] key: message``).
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable

from ...choices import FaultType, Reconfigure, Residuals
from ...choices import values as choice_values
from ...errors import ConfigError
from ...limits import MAX_REALIZATIONS, MAX_SEED, N_REASON, SEED_OFFSET, SEED_REASON

__all__ = [
    "check_counts_and_seeds",
    "check_name",
    "check_fault_grid",
    "check_scenario_times",
    "check_distinct",
    "check_tune_n",
    "check_scenario_designs",
    "NAME_PATTERN",
]

Err = Callable[[str, str, str], ConfigError]

#: A sweep's name: it names the default output folder (``sweep-<name>``), so a plain file name.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


def check_counts_and_seeds(sw: dict, th: dict, err: Err) -> None:
    """``[sweep] n / fault_free_n``, ``[thresholds] tune_n / validate_n`` at most 2**32; ``[sweep] seed`` and
    ``[thresholds] tune_seed`` in 0 .. 2**62 - 1 (the sweep tunes on ``seed + 1000003`` unless ``tune_seed``)."""
    for table, key, low in (
        ("sweep", "n", 1),
        ("sweep", "fault_free_n", 1),
        ("thresholds", "tune_n", 1),
        ("thresholds", "validate_n", 0),
    ):
        v = (sw if table == "sweep" else th).get(key)
        if v is not None and not low <= v <= MAX_REALIZATIONS:
            raise err(table, key, f"must be an integer in {low} .. 2**32 ({N_REASON}), got {v}")
    for table, key in (("sweep", "seed"), ("thresholds", "tune_seed")):
        v = (sw if table == "sweep" else th).get(key)
        if v is not None and not 0 <= v <= MAX_SEED:
            raise err(
                table,
                key,
                f"a seed is an integer in 0 .. 2**62 - 1 = {MAX_SEED} ({SEED_REASON}; the "
                f"tuning flights use seed + {SEED_OFFSET} unless [thresholds] tune_seed), got {v}",
            )


def check_name(sw: dict, err: Err) -> None:
    """``[sweep] name`` is a plain file name: it names the default output folder ``sweep-<name>``."""
    name = sw.get("name")
    if name is not None and not NAME_PATTERN.fullmatch(name):
        shown = name if len(name) <= 40 else name[:40] + "..."
        raise err(
            "sweep",
            "name",
            f"must be 1-64 letters, digits, '.', '_' or '-', starting with a letter or digit "
            f"(it names the output folder sweep-<name>), got {shown!r}",
        )


def check_fault_grid(gr: dict, fa: dict, err: Err) -> None:
    """The grid's fault types against their magnitudes and the ``[fault]`` table (as the simulator would
    refuse them after tuning): sinusoid amplitudes >= 0, gains >= -1, a frequency for sinusoid and
    intermittent faults, a duty in (0, 1], and one magnitude for stuck faults (they have none)."""
    types = gr.get("fault_type", [FaultType.BIAS])
    by_type = gr.get("magnitude_by_type", {})
    for t, v in by_type.items():
        if t not in types:
            raise err(
                "grid",
                "magnitude_by_type",
                f"{t!r} is not in the grid's fault_type ({', '.join(types)}): "
                "add it there or remove its magnitudes",
            )
        if not (
            isinstance(v, list)
            and v
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        ):
            raise err("grid", "magnitude_by_type", f"{t} = {v!r}: give a non-empty list of finite numbers")
    for t in types:
        _check_type_magnitudes(
            t,
            [float(x) for x in by_type.get(t, gr.get("magnitude", []))],
            "magnitude_by_type" if t in by_type else "magnitude",
            err,
        )
    periodic = [t for t in types if t in choice_values(FaultType) and FaultType(t).periodic]
    if periodic and "frequency" not in fa:
        raise err(
            "grid",
            "fault_type",
            f"{periodic[0]!r} faults need a frequency: add [fault] frequency = 0.5 (Hz, > 0)",
        )
    if "duty" in fa and not fa["duty"] <= 1:
        raise err(
            "fault",
            "duty",
            f"the fraction of each period an intermittent fault is on: in (0, 1], got {fa['duty']}",
        )


def _check_type_magnitudes(t: str, mags: list[float], key: str, err: Err) -> None:
    """One fault type's magnitudes (from ``key``): sinusoid amplitudes >= 0, gains >= -1, one for stuck."""
    if t == FaultType.SINUSOID and any(m < 0 for m in mags):
        raise err(
            "grid",
            key,
            f"a sinusoid amplitude must be >= 0 (fault_type includes 'sinusoid'), got {min(mags):g}",
        )
    if t == FaultType.GAIN and any(m < -1 for m in mags):
        raise err(
            "grid",
            key,
            "a gain fault reads (1 + magnitude) y, so magnitude must be >= -1 "
            f"(fault_type includes 'gain'), got {min(mags):g}",
        )
    if t == FaultType.STUCK and len(mags) > 1:
        raise err(
            "grid",
            key,
            "a stuck fault has no magnitude (the sensor holds its last value), so "
            "its cells would be the same flights under different labels: give it one magnitude, e.g. "
            "magnitude_by_type = { stuck = [0.0] }",
        )


def check_scenario_times(sc: dict, err: Err) -> None:
    """``[scenario] horizon`` and ``dt`` > 0 and ``eval_start`` in ``[0, horizon)``, named as themselves (not as
    the grid's onsets that they would put outside the flight)."""
    for key in ("horizon", "dt"):
        if key in sc and not sc[key] > 0:
            raise err("scenario", key, f"must be > 0 s, got {sc[key]}")
    if "eval_start" in sc and sc["eval_start"] < 0:
        raise err("scenario", "eval_start", f"must be >= 0 s, got {sc['eval_start']}")
    hz, start = sc.get("horizon", 60.0), sc.get("eval_start", 10.0)
    if not start < hz:
        key = "eval_start" if "eval_start" in sc else "horizon"
        raise err("scenario", key, f"eval_start = {start} s must be below horizon = {hz} s")


def check_distinct(gr: dict, err: Err) -> None:
    """No grid axis repeats a value (a repeated value is the same cells twice, "reused" in a fresh folder), nor
    a fault type's list of ``magnitude_by_type``."""
    for key, values in gr.items():
        lists = values.items() if isinstance(values, dict) else [(None, values)]
        for name, vals in lists:
            seen: list = []
            for v in vals if isinstance(vals, list) else []:
                if v in seen:
                    what = f"{v!r}" if name is None else f"{name} = {vals!r}: {v!r}"
                    raise err("grid", key, f"{what} appears twice: give each value once")
                seen.append(v)


def check_tune_n(spec, p: int) -> None:
    """``[thresholds] tune_n`` is enough flights for the target over ``p`` residuals: the error names the spec's
    line, before any tuning flight (the tuning's own check names ``n`` only)."""
    if spec.tune_n is None or spec.threshold_file is not None:
        return
    from ..decisions.thresholds import check_enough_runs

    try:
        check_enough_runs(spec.tune_n, spec.far, p, spec.correction, confidence=spec.confidence)
    except ConfigError as exc:
        ln = next(
            (i for i, line in enumerate(spec.text.splitlines(), 1) if re.match(r"\s*tune_n\s*=", line)), None
        )
        where = f"{spec.source}:{ln}" if ln else spec.source
        raise ConfigError(f"{where}: [thresholds] tune_n: {str(exc).removeprefix('n: ')}") from None


def check_scenario_designs(spec, designs: dict) -> None:
    """The scenarios flown against the designs, before any tuning flight.

    A variant flown with ``reconfigure = "replace"`` needs designs whose residuals are ``"imu"`` (the isolated
    sensor is replaced by its IMU-driven estimate): refused, naming the variant and the design, not when the
    first such point is simulated.  An ``imu`` table models the IMU the kinematic residuals read: when no
    design of the sweep has them, it is not used, which a warning says (shown with ``--quiet`` too).
    """
    paper = [name for name, d in designs.items() if getattr(d, "residuals", Residuals.PAPER) != Residuals.IMU]
    flown = dict.fromkeys(spec.grid.get("variant", ["default"]))
    if paper and len(paper) == len(designs) and any("imu" in spec.variant_scenario(v) for v in flown):
        warnings.warn(
            "the scenario's imu table models the IMU that IMU-driven residuals read; no design of this sweep "
            f"has them ({', '.join(paper)}: the paper's residuals), so the table is not used",
            stacklevel=3,
        )
    for v in flown:
        if spec.variant_scenario(v).get("reconfigure") != Reconfigure.REPLACE:
            continue
        if paper:
            table = "[scenario]" if "reconfigure" not in spec.variants.get(v, {}) else f"[variants.{v}]"
            ln = next(
                (
                    i
                    for i, line in enumerate(spec.text.splitlines(), 1)
                    if re.match(r"\s*reconfigure\s*=\s*[\"']replace[\"']", line)
                ),
                None,
            )
            where = f"{spec.source}:{ln}" if ln else spec.source
            raise ConfigError(
                f"{where}: {table} reconfigure = 'replace' replaces the isolated sensor by its IMU-driven "
                f"estimate: it needs designs with residuals 'imu'; design {paper[0]!r} has the paper's "
                "residuals: give an IMU design ('lpvjax design --residuals imu') or use reconfigure "
                "'accommodate' or 'bank'"
            )
