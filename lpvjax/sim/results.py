"""Simulation results: named arrays in memory, flattened to columns only when written to disk.

A :class:`SimResult` holds one table row per realization for what describes the flight (its fault, the
split time, the status) and named arrays for what the scan accumulated: :class:`~lpvjax.sim.blocks.evaluation.Peaks`
``(N, p)``, :class:`~lpvjax.sim.blocks.evaluation.Alarms` ``(N, p, J)`` and :class:`TrackingErrors` ``(N, t)``.
:meth:`SimResult.flat_table` flattens them into ``r{k}_peak_pre`` / ``track_{name}_rmse_post`` columns for
Parquet/CSV (layout in ``docs/interfaces.md`` section 2); :func:`load_result` reads them back.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..io import atomic_savez, atomic_write_json, atomic_write_table
from .blocks.evaluation import Alarms, Peaks

__all__ = ["TrackingErrors", "SimResult", "load_result", "ALARM_FILE_KEYS"]

#: Names of the alarm arrays in ``alarms.npz`` (besides ``thresholds``).
ALARM_FILE_KEYS = {
    "first_pre": "first_alarm_pre",
    "first_post": "first_alarm_post",
    "time_pre": "alarm_time_pre",
    "early": "early_alarm",
}


class TrackingErrors(NamedTuple):
    """RMS and peak tracking error ``x[tracked] - w`` per window (NaN where a window is empty): ``(N, t)``."""

    rmse_pre: Any
    rmse_post: Any
    peak_pre: Any
    peak_post: Any


@dataclasses.dataclass
class SimResult:
    """Result of :func:`lpvjax.sim.simulate`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per realization: ``realization``, the primary fault (``fault_sensor`` (-1: none),
        ``fault_type``, ``magnitude``, ``onset``, ``end``, ``frequency``, ``n_faults``), ``split`` (s, start
        of the post window; ``inf`` when the flight is not split) and ``status``.
    peaks : Peaks
        ``(N, p)`` residual peaks and persistent peaks per window (NaN where the window is empty).
    alarms : Alarms
        ``(N, p, J)`` first alarm times per window (``inf``: none), seconds in alarm before the split and the
        alarm-anchored onset response ``early`` (NaN: the column never alarmed).
    thresholds : ndarray (p, J)
        The threshold grid the alarms were recorded at (column 0: the operating point).
    tracking : TrackingErrors
        ``(N, t)`` tracking errors, in the order of ``meta["tracked"]``.
    meta : dict
        Configuration, seed, versions, design hash, sensor and tracked names, incidence, timings.
    traces : dict of ndarray or None
        Full time series of the first few realizations.
    """

    table: pd.DataFrame
    peaks: Peaks
    alarms: Alarms
    thresholds: np.ndarray
    tracking: TrackingErrors
    meta: dict[str, Any]
    traces: dict[str, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return len(self.table)

    @property
    def p(self) -> int:
        return int(self.thresholds.shape[0])

    @property
    def tracked(self) -> list[str]:
        return list(self.meta["tracked"])

    def subset(self, rows) -> SimResult:
        """The realizations selected by a boolean mask or an index array (traces dropped)."""
        idx = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows)
        take = lambda t: type(t)(*(None if a is None else np.asarray(a)[idx] for a in t))  # noqa: E731
        return SimResult(
            table=self.table.iloc[idx].reset_index(drop=True),
            peaks=take(self.peaks),
            alarms=take(self.alarms),
            thresholds=self.thresholds,
            tracking=take(self.tracking),
            meta=self.meta,
        )

    def flat_table(self) -> pd.DataFrame:
        """The table with the peaks and tracking errors as columns (the on-disk layout)."""
        cols: dict[str, Any] = {}
        for k in range(self.p):
            for name in Peaks._fields:
                cols[f"r{k}_{name}"] = np.asarray(getattr(self.peaks, name))[:, k]
        for j, s in enumerate(self.tracked):
            for name in TrackingErrors._fields:
                kind, window = name.split("_")
                cols[f"track_{s}_{kind}_{window}"] = np.asarray(getattr(self.tracking, name))[:, j]
        extra = pd.DataFrame(cols, index=self.table.index)
        return pd.concat([self.table, extra], axis=1)

    def save(self, out: str | Path, fmt: str = "parquet") -> Path:
        """Write ``realizations.parquet`` (or ``.csv``), ``alarms.npz``, ``run.json`` (and ``traces.npz``).

        ``run.json`` marks a complete result: it is removed first and written last, so an interrupted
        save never leaves a folder that reads as complete; files of an earlier result that this one
        does not write (the other table format, ``traces.npz``) are removed.
        """
        out = Path(out)
        if fmt not in ("parquet", "csv"):
            raise ConfigError(f"format must be parquet or csv, got {fmt!r}")
        (out / "run.json").unlink(missing_ok=True)
        (out / f"realizations.{'csv' if fmt == 'parquet' else 'parquet'}").unlink(missing_ok=True)
        if self.traces is None:
            (out / "traces.npz").unlink(missing_ok=True)
        atomic_write_table(out / f"realizations.{fmt}", self.flat_table(), fmt)
        atomic_savez(
            out / "alarms.npz",
            thresholds=self.thresholds,
            **{ALARM_FILE_KEYS[k]: np.asarray(v) for k, v in self.alarms._asdict().items() if v is not None},
        )
        if self.traces is not None:
            atomic_savez(out / "traces.npz", **self.traces)
        atomic_write_json(out / "run.json", self.meta)
        return out


def from_flat(
    flat: pd.DataFrame,
    alarms: dict[str, np.ndarray],
    meta: dict[str, Any],
    traces: dict[str, np.ndarray] | None = None,
) -> SimResult:
    """Rebuild a :class:`SimResult` from the on-disk layout (the inverse of :meth:`SimResult.flat_table`)."""
    thr = np.asarray(alarms["thresholds"], float)
    p = thr.shape[0]
    tracked = list(meta.get("tracked", []))
    peak_cols = [f"r{k}_{name}" for k in range(p) for name in Peaks._fields]
    trk_cols = [
        f"track_{s}_{name.split('_')[0]}_{name.split('_')[1]}"
        for s in tracked
        for name in TrackingErrors._fields
    ]
    missing = [c for c in peak_cols + trk_cols if c not in flat.columns]
    missing += [ALARM_FILE_KEYS[k] for k in Alarms._fields if ALARM_FILE_KEYS[k] not in alarms]
    if missing:
        raise ConfigError(
            f"result lacks {missing[:4]}{' ...' if len(missing) > 4 else ''}: it was made by an older "
            "version of lpvjax; re-run with --force"
        )
    peaks = Peaks(
        *(np.column_stack([flat[f"r{k}_{name}"].to_numpy(float) for k in range(p)]) for name in Peaks._fields)
    )
    t = len(tracked)
    tracking = TrackingErrors(
        *(
            np.column_stack(
                [
                    flat[f"track_{s}_{name.split('_')[0]}_{name.split('_')[1]}"].to_numpy(float)
                    for s in tracked
                ]
            )
            if t
            else np.zeros((len(flat), 0))
            for name in TrackingErrors._fields
        )
    )
    al = Alarms(*(np.asarray(alarms[ALARM_FILE_KEYS[k]], float) for k in Alarms._fields))
    table = flat.drop(columns=peak_cols + trk_cols)
    return SimResult(
        table=table, peaks=peaks, alarms=al, thresholds=thr, tracking=tracking, meta=meta, traces=traces
    )


def load_result(path: str | Path) -> SimResult:
    """Read a folder written by :meth:`SimResult.save` / ``lpvjax simulate``.

    Raises
    ------
    ConfigError
        Missing files.
    """
    path = Path(path)
    tab = path / "realizations.parquet"
    if not tab.exists():
        tab = path / "realizations.csv"
    for f in (tab, path / "alarms.npz", path / "run.json"):
        if not f.exists():
            raise ConfigError(f"simulation result {f} not found; run 'lpvjax simulate --out {path}' first")
    flat = pd.read_parquet(tab) if tab.suffix == ".parquet" else pd.read_csv(tab)
    with np.load(path / "alarms.npz") as z:
        alarms = {k: z[k] for k in z.files}
    traces = None
    if (path / "traces.npz").exists():
        with np.load(path / "traces.npz") as z:
            traces = {k: z[k] for k in z.files}
    return from_flat(flat, alarms, json.loads((path / "run.json").read_text()), traces)
