"""What a thresholds file was tuned on, and what the flights decided at it: the checks of ``lpvjax tune
--scenario`` and ``lpvjax simulate --thresholds`` (tune on what you fly; say when every flight is
pre-alarmed instead of printing only its status counts)."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ConfigError
from ...sim.builtin_scenarios import BUILTIN

__all__ = ["scenario_conditions", "scenario_mismatch", "decision_counts", "decision_lines", "PRE_ALARM_WARN"]

#: Keys of a scenario that are not the flight conditions thresholds depend on (the faults are removed for
#: tuning; the window and the step are checked and recorded on their own).
_NOT_TUNED = ("name", "description", "faults", "split_at", "reconfigure")
_WINDOW = ("horizon", "dt", "eval_start")
_NOT_CONDITIONS = _NOT_TUNED + _WINDOW

#: A share of pre-alarmed faulty flights above this is warned about (the thresholds do not fit the flights).
PRE_ALARM_WARN = 0.05


def scenario_conditions(name_or_path: str | Path, window: bool = True) -> dict[str, Any]:
    """The flight conditions of a built-in or TOML scenario without its faults: the overrides of the
    fault-free base that thresholds are tuned on (initial estimate, references, disturbance, plant, ...;
    with ``window`` also its own horizon, step and evaluation start).

    Raises
    ------
    ConfigError
        Unknown name or unreadable file (naming it).
    """
    s = str(name_or_path)
    if s in BUILTIN:
        data = copy.deepcopy(BUILTIN[s])
    else:
        try:
            data = tomllib.loads(Path(s).read_text())
        except FileNotFoundError:
            raise ConfigError(f"scenario file {s} not found") from None
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"scenario file {s}: {' '.join(str(exc).split())}") from None
    base = BUILTIN["fault-free"]
    drop = _NOT_TUNED if window else _NOT_CONDITIONS
    return {k: v for k, v in data.items() if k not in drop and base.get(k, object()) != v}


def scenario_mismatch(thr_file: dict, flown: str | Path) -> str | None:
    """One line when the scenario ``flown`` differs in its flight conditions from the one the thresholds
    file was tuned on (``None`` when they agree)."""
    tuned = {k: v for k, v in (thr_file.get("scenario") or {}).items() if k not in _NOT_CONDITIONS}
    flew = scenario_conditions(flown, window=False)
    if flew == tuned:
        return None
    name = thr_file.get("scenario_name", "fault-free")
    diff = sorted(k for k in set(tuned) | set(flew) if tuned.get(k, None) != flew.get(k, None))
    return (
        f"warning: the thresholds were tuned on scenario {name!r}, this run flies {str(flown)!r} (differs in "
        f"{', '.join(diff)}): expect other false-alarm rates; tune on what you fly "
        f"(lpvjax tune --scenario {flown})"
    )


def decision_counts(table: pd.DataFrame) -> dict[str, int]:
    """Counts of a decided realizations table: ``valid``, ``faulty`` (valid faulty flights), ``pre_alarmed``,
    ``evaluable``, ``detected``, ``isolated`` (correctly), ``fault_free``, ``false_alarm`` (valid fault-free)."""
    ok = table["status"].to_numpy() == "ok"
    faulty = ok & (table["fault_sensor"].to_numpy() >= 0)
    free = ok & ~faulty
    flag = lambda c: table[c].fillna(False).to_numpy(bool) if c in table else np.zeros(len(table), bool)  # noqa: E731
    pre = faulty & flag("pre_alarmed")
    ev = faulty & ~pre
    det = ev & flag("detected")
    iso = (
        det & (table["isolated"].to_numpy(int) == table["fault_sensor"].to_numpy(int))
        if "isolated" in table
        else np.zeros(len(table), bool)
    )
    return {
        "valid": int(ok.sum()),
        "faulty": int(faulty.sum()),
        "pre_alarmed": int(pre.sum()),
        "evaluable": int(ev.sum()),
        "detected": int(det.sum()),
        "isolated": int(iso.sum()),
        "fault_free": int(free.sum()),
        "false_alarm": int((free & flag("false_alarm")).sum()),
    }


def decision_lines(c: dict[str, int]) -> tuple[str, str | None]:
    """The counts in one line, and a one-line warning when more than :data:`PRE_ALARM_WARN` of the faulty
    flights are pre-alarmed (``None`` otherwise)."""
    line = (
        f"decisions: {c['faulty']} valid faulty flights, {c['pre_alarmed']} pre-alarmed (a false alarm "
        f"before onset), {c['evaluable']} evaluable: {c['detected']} detected, {c['isolated']} correctly isolated"
    )
    if c["fault_free"]:
        line += f"; {c['fault_free']} fault-free flights, {c['false_alarm']} with a false alarm"
    warn = None
    if c["faulty"] and c["pre_alarmed"] > PRE_ALARM_WARN * c["faulty"]:
        warn = (
            f"warning: {c['pre_alarmed']}/{c['faulty']} = {100 * c['pre_alarmed'] / c['faulty']:.0f} % of the "
            "faulty flights are pre-alarmed, so they have no detection, delay or isolation: the thresholds are "
            "too low for these flights (tune on this scenario: lpvjax tune --scenario, or start the evaluation "
            "later: --eval-start)"
        )
    return line, warn
