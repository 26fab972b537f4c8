"""Simulated against real: the simulator's predicted rates beside the rates measured on recorded flights.

A sweep flown with the suite fitted on the logs (``lpvjax fit-noise``), the replay's design and thresholds and
its detection window (``[fault] duration``) predicts, per fault cell, the detection rate that injecting the same
fault into the recorded readings measures (``lpvjax replay --inject``), and, from its fault-free flights, the
rate of flights with a false alarm per flight-hour.  A cell *agrees* when the simulated rate lies inside the real
data's 95 % interval; the report lists the cells that do not, with the side they fall on.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...choices import Detector
from ...errors import ConfigError
from ..stats.intervals import poisson_rate_interval
from .common import md_table

__all__ = ["load_predicted", "agreement", "agreement_lines"]

#: Magnitudes of a real and a simulated cell are the same within this (relative) tolerance.
MAGNITUDE_RTOL = 1e-9
_COLUMNS = ("sensor", "fault_type", "magnitude", "detection_rate", "detection_rate_lo", "detection_rate_hi")


def load_predicted(folder: str | Path) -> pd.DataFrame:
    """The GOS cells of the sweep in ``folder`` (its ``summary.csv``), one row per fault cell and one fault-free
    row (``sensor == "none"``).

    Raises
    ------
    ConfigError
        No summary, or a cell present in several variants, onsets, persistences or designs (the prediction
        would be ambiguous).
    """
    path = Path(folder) / "summary.csv"
    try:
        t = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ConfigError(
            f"--predicted {folder}: cannot read {path} ({exc}); give a sweep's output folder"
        ) from None
    missing = [c for c in (*_COLUMNS, "fault_sensor") if c not in t.columns]
    if missing:
        raise ConfigError(
            f"--predicted {folder}: {path} lacks the columns {missing}; give a sweep's output folder"
        )
    if "detector" in t.columns:
        t = t[t["detector"] == Detector.GOS.value]
    key = ["sensor", "fault_type", "magnitude"]
    dup = t[t.duplicated(key, keep=False)]
    if len(dup):
        r = dup.iloc[0]
        raise ConfigError(
            f"--predicted {folder}: the cell {r['fault_type']} {r['sensor']} {r['magnitude']:g} is in several "
            "rows (variants, onsets, persistences or designs); give a sweep with one of each"
        )
    return t.reset_index(drop=True)


def agreement(pooled: pd.DataFrame, predicted: pd.DataFrame) -> pd.DataFrame:
    """Per real cell of ``pooled`` (:func:`lpvjax.evaluate.report.replay_report.pooled_detection`) the simulated
    rate of the same cell: columns ``sensor, fault_type, magnitude``, the real ``detected_rate/_lo/_hi``, the
    simulated ``sim_rate/_lo/_hi`` (NaN when the sweep has no such cell) and ``agrees`` (the simulated rate inside
    the real interval; NaN without a simulated cell)."""
    faulty = predicted[predicted["sensor"] != "none"]
    rows = []
    for _, r in pooled.iterrows():
        hit = faulty[
            (faulty["sensor"] == r["sensor"])
            & (faulty["fault_type"] == r["fault_type"])
            & np.isclose(faulty["magnitude"], float(r["magnitude"]), rtol=MAGNITUDE_RTOL, atol=0.0)
        ]
        s = hit.iloc[0] if len(hit) else None
        sim = (
            (s["detection_rate"], s["detection_rate_lo"], s["detection_rate_hi"])
            if s is not None
            else (math.nan,) * 3
        )
        agrees = (
            bool(r["detected_lo"] <= sim[0] <= r["detected_hi"])
            if s is not None and np.isfinite(sim[0])
            else math.nan
        )
        rows.append(
            {
                "sensor": r["sensor"],
                "fault_type": r["fault_type"],
                "magnitude": float(r["magnitude"]),
                "detected_rate": float(r["detected_rate"]),
                "detected_lo": float(r["detected_lo"]),
                "detected_hi": float(r["detected_hi"]),
                "sim_rate": float(sim[0]),
                "sim_lo": float(sim[1]),
                "sim_hi": float(sim[2]),
                "agrees": agrees,
            }
        )
    return pd.DataFrame(rows)


def _overlap(t: pd.DataFrame) -> np.ndarray:
    """Cells whose real and simulated intervals share a point."""
    return ((t["sim_lo"] <= t["detected_hi"]) & (t["detected_lo"] <= t["sim_hi"])).to_numpy(bool)


def _pct(v: float, lo: float, hi: float) -> str:
    return "–" if not np.isfinite(v) else f"{100 * v:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def agreement_lines(
    table: pd.DataFrame, predicted: pd.DataFrame, real_alarms: int, real_hours: float, source: str
) -> list[str]:
    """The report's section "Simulated against real": the cells side by side and the false-alarm rates."""
    L = ["## Simulated against real\n"]
    free = predicted[predicted["sensor"] == "none"]
    if len(free) and real_hours > 0 and "false_alarm_flights_per_hour" in free.columns:
        f = free.iloc[0]
        rate, lo, hi = (float(np.asarray(a)) for a in poisson_rate_interval(real_alarms, real_hours))
        inside = lo <= float(f["false_alarm_flights_per_hour"]) <= hi
        L.append(
            f"The simulator's prediction is the sweep in `{source}`. **False alarms**: the real flights "
            f"{rate:.2g} flights with an alarm per flight-hour [{lo:.2g}, {hi:.2g}] (Garwood 95 %); simulated "
            f"{float(f['false_alarm_flights_per_hour']):.2g} [{float(f['false_alarm_flights_per_hour_lo']):.2g}, "
            f"{float(f['false_alarm_flights_per_hour_hi']):.2g}] ({int(f['n_valid'])} fault-free flights): "
            + ("inside the real interval.\n" if inside else "**outside** the real interval.\n")
        )
    if not len(table):
        return L
    compared = table[table["agrees"].notna()]
    n_in = int(compared["agrees"].astype(bool).sum())
    L.append(
        f"**Detection**: the simulated rate lies inside the real 95 % interval in {n_in} of {len(compared)} cells "
        f"({100 * n_in / max(len(compared), 1):.0f} %)"
        + (
            f"; {len(table) - len(compared)} real cells have no simulated cell"
            if len(compared) < len(table)
            else ""
        )
        + f"; the two intervals overlap in {int(_overlap(compared).sum())}. Real: pooled over the logs, its "
        "interval resampling the logs; simulated: the sweep's cell and its interval.\n"
    )
    show = pd.DataFrame(
        {
            "sensor": table["sensor"],
            "fault_type": table["fault_type"],
            "magnitude": table["magnitude"],
            "real": [_pct(*r) for r in table[["detected_rate", "detected_lo", "detected_hi"]].to_numpy()],
            "simulated": [_pct(*r) for r in table[["sim_rate", "sim_lo", "sim_hi"]].to_numpy()],
            "agrees": [
                "–"
                if not isinstance(a, bool)
                else "yes"
                if a
                else ("no: simulated higher" if s > d else "no: simulated lower")
                for a, s, d in zip(table["agrees"], table["sim_rate"], table["detected_rate"])
            ],
        }
    )
    L.append(md_table(show) + "\n")
    return L
