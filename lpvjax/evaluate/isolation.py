"""Detection and isolation decisions of the GOS scheme (Eq. 35, Table 2): alarms -> signature -> sensor.

Decision codes of ``isolated``: a sensor index ``0..p-1``; ``NONE = -1`` (no residual alarmed after onset);
``UNKNOWN = -2`` (the signature matches no column, or several identical columns, of the incidence matrix --
never a guess).  Persistence (an alarm needs ``P`` consecutive samples above the threshold) is already folded
into the simulator's alarm arrays.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..errors import ConfigError
from .rules import NONE, UNKNOWN, apply_rule, match_columns, window_rule

__all__ = ["NONE", "UNKNOWN", "ok_rows", "fault_free_rows", "split_times", "match_signature", "isolate_signatures", "isolate",
           "decide"]



def ok_rows(table: pd.DataFrame) -> np.ndarray:
    """Realizations whose status is ``ok`` (diverged and non-finite flights get no alarms)."""
    return (table["status"].to_numpy() == "ok") if "status" in table.columns else np.ones(len(table), bool)


def fault_free_rows(table: pd.DataFrame) -> np.ndarray:
    """Realizations without a fault (``fault_sensor < 0``)."""
    return table["fault_sensor"].to_numpy() < 0


def split_times(table: pd.DataFrame) -> np.ndarray:
    """Start of each flight's post window (s; ``inf`` when the flight is not split)."""
    return table["split"].to_numpy(float) if "split" in table.columns else np.full(len(table), np.inf)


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
    signature (see :func:`lpvjax.evaluate.rules.window_rule`)."""
    return window_rule(first_post, incidence, window)


def decide(
    result: Any,
    threshold_column: int = 0,
    incidence=None,
    window: float = 2.0,
    rule: str = "window",
    directions=None,
    noise=None,
) -> pd.DataFrame:
    """Per-realization decisions at one threshold column of a SimResult.

    Parameters
    ----------
    result : SimResult
        Has ``table``, ``alarms`` (``first_pre``/``first_post`` of shape (N, p, J)) and ``meta``.
    threshold_column : int
        Which threshold vector ``result.thresholds[:, j]`` to decide at.
    incidence : array_like (p, p), optional
        The design's incidence matrix; defaults to ``result.meta["incidence"]``.
    window : float
        Isolation decision window (s) after the first post-onset alarm.
    rule : {"window", "earliest", "directional"}
        Isolation rule (:mod:`lpvjax.evaluate.rules`).
    directions, noise : optional
        The design's fault directions and the fault-free onset statistics ``(mean, std)``, needed by
        ``"directional"``.

    Returns
    -------
    DataFrame
        A copy of ``result.table`` with ``false_alarm`` (any alarm in
        ``[eval_start, onset)``; for fault-free realizations any alarm in
        ``[eval_start, T]``, before or after their split), ``detected`` (any alarm in ``[onset, T]``
        of a faulty realization), ``detection_time`` (s, first alarm at or
        after onset, NaN when none), ``detection_delay`` (time minus onset),
        ``isolated`` (see module doc) and ``signature`` (e.g. ``"1101"``).
        Realizations whose status is not ``"ok"`` get no alarms.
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
            raise ConfigError("incidence: pass the design's incidence matrix (design.arrays['incidence'])")
    ok = ok_rows(table)
    faulty = ~fault_free_rows(table)
    fpre = np.where(ok[:, None], pre[:, :, threshold_column], np.inf)
    fpost = np.where((ok & faulty)[:, None], post[:, :, threshold_column], np.inf)
    # a fault-free flight split at t_split (a sweep's twin) false-alarms anywhere in [eval_start, T]
    split = np.isfinite(split_times(table))
    free_post = np.where((ok & ~faulty & split)[:, None], post[:, :, threshold_column], np.inf)
    early = getattr(getattr(result, "peaks", None), "early", None)
    iso, sig = apply_rule(rule, fpost, incidence, window, early=early, directions=directions, noise=noise)
    t_det = fpost.min(axis=1)
    out = table.copy()
    out["false_alarm"] = np.isfinite(fpre).any(axis=1) | np.isfinite(free_post).any(axis=1)
    out["detected"] = np.isfinite(t_det)
    out["detection_time"] = np.where(np.isfinite(t_det), t_det, np.nan)
    out["detection_delay"] = out["detection_time"] - table["onset"].to_numpy(float)
    out["isolated"] = iso
    out["signature"] = ["".join("1" if b else "0" for b in row) for row in sig]
    return out
