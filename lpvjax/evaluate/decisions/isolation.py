"""Detection and isolation decisions of the GOS scheme (Eq. 35, Table 2): alarms -> signature -> sensor.

Decision codes of ``isolated``: a sensor index ``0..p-1``; ``NONE = -1`` (no new alarm in the detection
interval); ``UNKNOWN = -2`` (the signature matches no column, or several identical columns, of the incidence
matrix -- never a guess); ``PRE_ALARMED = -3`` (the flight already had a false alarm before onset: its
post-onset alarms cannot be told apart from an alarm still active at onset, so it is no detection, no miss
and no isolation, and is counted in its own column).  Persistence (an alarm needs ``P`` consecutive samples
above the threshold) is already folded into the simulator's alarm arrays.

Definitions (``docs/sweeps.md``, Decisions):

* **false alarm** -- an alarm in ``[eval_start, onset)`` of a faulty flight, anywhere in ``[eval_start, T]``
  of a fault-free one;
* **pre-alarmed** -- a valid faulty flight with a false alarm.  The simulator records only the first alarm
  time per window, so an alarm raised before onset and still active at the split sample reads
  ``first_post == onset`` exactly, like a fault detected at once; such flights are set apart;
* **detection interval** -- ``[onset, stop)`` with ``stop = end + after_end`` for a fault with a finite end,
  ``T`` otherwise: alarms after the fault is over are not detections;
* **detection** -- a *new* alarm (the flight is not pre-alarmed, so nothing was in alarm before onset) in the
  detection interval on a residual that responds to the fault (``incidence[r, sensor] = 1``); an alarm only
  on residuals outside the fault's incidence column is recorded as ``other_alarm``, not as a detection; a fault
  of the IMU (a target after the sensors, :func:`lpvjax.sim.faults.fault_targets`) reaches every filter through
  its input, so every residual responds to it, and no isolation to a sensor is correct for it;
* **signature** -- the residuals whose first alarm in the detection interval lies within ``window`` s of the
  earliest one (any residual: the isolator does not know the fault);
* **onset response** of the directional rule -- each residual's largest value over ``early_window`` s from the
  first alarm (``anchor="alarm"``, causal, the default: the flight is not pre-alarmed, so that alarm is its
  first after onset) or from the true onset (``anchor="onset"``, a reference that reads the onset, not a bound: a deployed monitor does not
  know the onset).  Either is over the same detected flights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ...choices import Rule
from ...design.directions import fault_directions
from ...errors import ConfigError
from ...sim.faults import target_name
from .rules import NONE, UNKNOWN, apply_rule, match_columns, window_rule

__all__ = [
    "flight_table",
    "directional_inputs",
    "NONE",
    "detection_delays",
    "UNKNOWN",
    "PRE_ALARMED",
    "ANCHORS",
    "ORACLE_COLUMN",
    "ORACLE_METRIC",
    "onset_response",
    "ok_rows",
    "fault_free_rows",
    "split_times",
    "detection_stop",
    "match_signature",
    "isolate_signatures",
    "isolate",
    "decision_arrays",
    "decide",
    "decision_label",
]

PRE_ALARMED = -3
#: Where the directional rule's onset response starts: at the first alarm (causal) or at the true onset (oracle).
ANCHORS = ("alarm", "onset")
#: The sweep's column of the directional rule anchored at the true onset (a reference, not a causal decision),
#: and its accuracy metric (:func:`lpvjax.evaluate.decisions.metrics.cell_metrics`).
ORACLE_COLUMN = "isolated_directional_oracle"
ORACLE_METRIC = "isolation_accuracy_directional_oracle"


def onset_response(result: Any, threshold_column: int = 0, anchor: str = "alarm") -> np.ndarray:
    """The ``(N, p)`` onset response the directional rule reads (see :func:`decide`, ``anchor``).

    Raises
    ------
    ConfigError
        An unknown anchor, or ``"alarm"`` for a result without the alarm-anchored onset response.
    """
    if anchor not in ANCHORS:
        raise ConfigError(f"anchor: expected one of {', '.join(ANCHORS)}, got {anchor!r}")
    if anchor == "onset":
        return np.asarray(result.peaks.early, float)
    early = getattr(getattr(result, "alarms", None), "early", None)
    if early is None:
        raise ConfigError(
            "the result has no alarm-anchored onset response (alarms.npz: early_alarm; written by "
            "an older lpvjax): simulate it again, or decide with anchor='onset' (the onset-anchored reference)"
        )
    return np.asarray(early, float)[:, :, threshold_column]


def decision_label(code: int, names=None) -> str:
    """Human label of a decision code (a sensor name, ``none``, ``unknown`` or ``pre-alarmed``)."""
    code = int(code)
    special = {NONE: "none", UNKNOWN: "unknown", PRE_ALARMED: "pre-alarmed"}
    if code in special:
        return special[code]
    return target_name(code, names) if names is not None and code >= 0 else f"sensor {code}"


def ok_rows(table: pd.DataFrame) -> np.ndarray:
    """Realizations whose status is ``ok`` (diverged and non-finite flights get no alarms)."""
    return (table["status"].to_numpy() == "ok") if "status" in table.columns else np.ones(len(table), bool)


def fault_free_rows(table: pd.DataFrame) -> np.ndarray:
    """Realizations without a fault (``fault_sensor < 0``)."""
    return table["fault_sensor"].to_numpy() < 0


def split_times(table: pd.DataFrame) -> np.ndarray:
    """Start of each flight's post window (s; ``inf`` when the flight is not split)."""
    return table["split"].to_numpy(float) if "split" in table.columns else np.full(len(table), np.inf)


def detection_stop(table: pd.DataFrame, after_end: float = 0.0, horizon: float = math.inf) -> np.ndarray:
    """End of each flight's detection interval (s): ``end + after_end`` for a fault with a finite end,
    else ``horizon`` (``inf`` by default: the whole post window)."""
    if not (after_end >= 0 and math.isfinite(after_end)):
        raise ConfigError(f"after_end: must be a finite number >= 0 s, got {after_end}")
    end = table["end"].to_numpy(float) if "end" in table.columns else np.full(len(table), np.inf)
    end = np.where(np.isnan(end), np.inf, end)
    return np.where(np.isfinite(end), end + after_end, horizon)


def _incidence(incidence, p: int) -> np.ndarray:
    inc = np.asarray(incidence)
    if inc.shape != (p, p):
        raise ConfigError(f"incidence: expected shape ({p}, {p}) for {p} residuals, got {inc.shape}")
    return inc.astype(bool)


def match_signature(signature: Sequence[bool], incidence) -> int:
    """Match one signature against the incidence matrix columns.

    Parameters
    ----------
    signature : sequence of bool, length p
        Which residuals alarmed.
    incidence : array_like (p, p)
        ``[r, k] = 1`` when residual r responds to a fault on sensor k.

    Returns
    -------
    int
        Sensor index for a unique exact match, :data:`NONE` when nothing
        alarmed, :data:`UNKNOWN` otherwise.
    """
    s = np.asarray(signature, bool)[None, :]
    return int(isolate_signatures(s, incidence)[0])


def isolate_signatures(sig: np.ndarray, incidence) -> np.ndarray:
    """Vectorised :func:`match_signature` over an (N, p) boolean array."""
    sig = np.asarray(sig, bool)
    return match_columns(sig, _incidence(incidence, sig.shape[1]))


def isolate(first_post: np.ndarray, incidence, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The peak-signature (``"window"``) rule: residuals alarming within ``window`` s of the first one form the
    signature (see :func:`lpvjax.evaluate.decisions.rules.window_rule`)."""
    return window_rule(first_post, incidence, window)


def _any_per_row(a: np.ndarray) -> np.ndarray:
    """Row-wise "any" of a 2-D boolean array: (N,)."""
    return np.any(a, axis=1)  # the function, not the method: the method's stub allows a 0-d bool for any axis


def decision_arrays(
    table: pd.DataFrame,
    first_pre: np.ndarray,
    first_post: np.ndarray,
    incidence,
    window: float = 2.0,
    after_end: float = 0.0,
    rule: str = Rule.WINDOW,
    early: np.ndarray | None = None,
    directions=None,
    noise=None,
) -> dict[str, np.ndarray]:
    """Per-flight decisions from the first alarm times of one threshold column (see the module doc).

    Parameters
    ----------
    table : DataFrame
        ``status``, ``fault_sensor``, ``onset``, ``split`` and optionally ``end``.
    first_pre, first_post : ndarray (N, p)
        First alarm time of each residual before / from the split (``inf``: never).
    incidence : array_like (p, p)
    window : float
        Isolation decision window (s).
    after_end : float
        Seconds after a finite fault end during which a new alarm still counts (default 0).
    rule : {"window", "earliest", "directional"}
        Isolation rule (:mod:`lpvjax.evaluate.decisions.rules`); ``early``, ``directions`` and ``noise`` are the
        onset response (N, p), the design's fault directions and the fault-free onset statistics
        ``(mean, std)`` that ``"directional"`` needs.

    Returns
    -------
    dict of ndarray (N,)
        ``false_alarm``, ``pre_alarmed``, ``alarmed`` (a new alarm on any residual in the detection
        interval), ``detected``, ``other_alarm`` (alarmed, but only outside the fault's incidence
        column), ``detection_time`` (NaN when not detected), ``isolated``, ``signature`` (N, p) bool (the
        rule's: for ``"directional"`` the chosen sensor's incidence column), ``alarm_signature`` (N, p) bool
        (the residuals that alarmed within ``window`` of the first alarm, whatever the rule) and ``stop``
        (end of the detection interval).
    """
    pre = np.asarray(first_pre, float)
    post = np.asarray(first_post, float)
    n, p = pre.shape
    inc = _incidence(incidence, p)
    ok = ok_rows(table)
    sensor = table["fault_sensor"].to_numpy(int)
    faulty = sensor >= 0
    split = np.isfinite(split_times(table))
    pre_any = _any_per_row(np.isfinite(np.where(ok[:, None], pre, np.inf)))
    # a fault-free flight split at t_split (a sweep's twin) false-alarms anywhere in [eval_start, T]
    free_post = _any_per_row(np.isfinite(np.where((ok & ~faulty & split)[:, None], post, np.inf)))
    pre_alarmed = ok & faulty & pre_any
    live = ok & faulty & ~pre_alarmed
    stop = detection_stop(table, after_end)
    fp = np.where(live[:, None] & (post < stop[:, None]), post, np.inf)
    iso, sig = apply_rule(rule, fp, inc, window, early=early, directions=directions, noise=noise)
    # what alarmed, whatever the rule: the residuals alarming within `window` of the first alarm
    t1 = fp.min(axis=1, keepdims=True)
    alarm_sig = np.isfinite(fp) & (fp <= t1 + window)
    responds = np.zeros((n, p), bool)
    # residuals that respond to each flight's faulty sensor; the IMU (targets p..) feeds every filter
    on_sensor = faulty & (sensor < p)
    responds[on_sensor] = inc[:, sensor[on_sensor]].T
    responds[faulty & (sensor >= p)] = True
    t_det = np.where(responds, fp, np.inf).min(axis=1)
    alarmed = _any_per_row(np.isfinite(fp))
    detected = np.isfinite(t_det)
    return {
        "false_alarm": pre_any | free_post,
        "pre_alarmed": pre_alarmed,
        "alarmed": alarmed,
        "detected": detected,
        "other_alarm": alarmed & ~detected,
        "detection_time": np.where(detected, t_det, np.nan),
        "isolated": np.where(pre_alarmed, PRE_ALARMED, iso).astype(int),
        "signature": sig,
        "alarm_signature": alarm_sig,
        "stop": stop,
    }


#: How far below its onset a detection may be and still be at the onset: a float32 flight's sample times round an
#: onset float32 cannot represent (4.01 s) to a neighbour, a few units of float32 precision away.
ONSET_ROUNDING = 8 * float(np.finfo(np.float32).eps)


def directional_inputs(design: Any, noise: Any) -> dict[str, Any]:
    """What :func:`decide`'s directional rule reads besides the result: the design's fault directions and the
    fault-free onset statistics ``noise = (mean, std)`` the thresholds were tuned with."""
    return {"directions": fault_directions(design), "noise": noise}


def flight_table(result: Any, decisions: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per flight: the result's flat table (faults, status, residual peaks, tracking errors) with the
    columns :func:`decide` added (``decisions``, when given), without the tuning-only moments (``cal_*``)."""
    d = result.flat_table()
    if decisions is not None:
        d = pd.concat([d, decisions.drop(columns=result.table.columns)], axis=1)
    return d.drop(columns=[c for c in d.columns if c.startswith("cal_")])


def detection_delays(detection_time: np.ndarray, onset: np.ndarray) -> np.ndarray:
    """``detection_time - onset``, with a detection below its onset by no more than the float32 rounding of
    the onset (:data:`ONSET_ROUNDING` relative, at least absolute) counted at the onset: delay 0, never a
    negative delay (a float32 sweep's onset of 4.01 s would else give -2.3e-07 s).  Every other value (NaN,
    inf, a true delay) is the difference as it is."""
    delay = detection_time - onset
    tol = ONSET_ROUNDING * np.maximum(np.abs(onset), 1.0)
    with np.errstate(invalid="ignore"):
        return np.where((delay < 0) & (delay >= -tol), 0.0, delay)


def decide(
    result: Any,
    threshold_column: int = 0,
    incidence=None,
    window: float = 2.0,
    after_end: float = 0.0,
    rule: str = Rule.WINDOW,
    directions=None,
    noise=None,
    anchor: str = "alarm",
) -> pd.DataFrame:
    """Per-realization decisions at one threshold column of a SimResult (definitions: module doc).

    Parameters
    ----------
    result : SimResult
        Has ``table``, ``alarms`` (``first_pre``/``first_post`` of shape (N, p, J)) and ``meta``.
    threshold_column : int
        Which threshold vector ``result.thresholds[:, j]`` to decide at.
    incidence : array_like (p, p), optional
        The design's incidence matrix; defaults to ``result.meta["incidence"]``.
    window : float
        Isolation decision window (s) after the first alarm in the detection interval.
    after_end : float
        Seconds after a finite fault end during which a new alarm still counts as a detection.
    rule : {"window", "earliest", "directional"}
        Isolation rule (:mod:`lpvjax.evaluate.decisions.rules`).
    directions, noise : optional
        The design's fault directions and the fault-free onset statistics ``(mean, std)``, needed by
        ``"directional"``.
    anchor : {"alarm", "onset"}
        Where the directional rule's onset response starts (:data:`ANCHORS`): ``"alarm"`` (default, causal)
        the residuals over the ``early_window`` from the column's first alarm (``result.alarms.early``), what a
        deployed monitor can read; ``"onset"`` the same window from the *true* onset (``result.peaks.early``),
        which a monitor does not know: a reference, not a bound.  The other rules read alarm times only (causal).

    Returns
    -------
    DataFrame
        A copy of ``result.table`` with ``false_alarm``, ``pre_alarmed``, ``alarmed``, ``detected``,
        ``other_alarm``, ``detection_time`` (s, NaN when not detected), ``detection_delay`` (time minus
        onset), ``isolated`` (see module doc), ``signature`` (e.g. ``"1101"``, residual ``k`` -- the one
        without sensor ``k`` -- at position ``k``; the rule's) and ``alarm_signature`` (the residuals that
        alarmed within ``window`` of the first alarm, in the same layout).  Realizations whose status is not ``"ok"`` get no alarms.
    """
    table = result.table
    pre = np.asarray(result.alarms.first_pre, float)
    post = np.asarray(result.alarms.first_post, float)
    if pre.ndim != 3 or pre.shape[0] != len(table):
        raise ConfigError(f"alarms: first_alarm_pre has shape {pre.shape}, expected (N={len(table)}, p, J)")
    J = pre.shape[2]
    if not -J <= threshold_column < J:
        raise ConfigError(f"threshold_column: {threshold_column} out of range for {J} threshold columns")
    if incidence is None:
        incidence = (getattr(result, "meta", {}) or {}).get("incidence")
        if incidence is None:
            raise ConfigError("incidence: pass the design's incidence matrix (design.incidence)")
    early = onset_response(result, threshold_column, anchor) if rule == Rule.DIRECTIONAL else None
    a = decision_arrays(
        table,
        pre[:, :, threshold_column],
        post[:, :, threshold_column],
        incidence,
        window,
        after_end,
        rule,
        early,
        directions,
        noise,
    )
    out = table.copy()
    for k in ("false_alarm", "pre_alarmed", "alarmed", "detected", "other_alarm", "detection_time"):
        out[k] = a[k]
    out["detection_delay"] = detection_delays(
        out["detection_time"].to_numpy(float), table["onset"].to_numpy(float)
    )
    out["isolated"] = a["isolated"]
    out["signature"] = ["".join("1" if b else "0" for b in row) for row in a["signature"]]
    out["alarm_signature"] = ["".join("1" if b else "0" for b in row) for row in a["alarm_signature"]]
    return out
