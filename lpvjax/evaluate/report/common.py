"""Shared pieces of the sweep report: the cell keys of a variant, markdown tables, interval text, lookups."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from ...sim.faults import IMU_TARGETS, target_name
from ..decisions import metrics as M
from ..decisions.points import CELL_KEYS
from ..decisions.roc import same_value
from .plots import residual_label

__all__ = [
    "VARIANT",
    "MDF_BY",
    "ReportContext",
    "md_table",
    "min_valid",
    "ci_text",
    "key_value",
    "cell_key",
    "cell_lookup",
    "variants_of",
    "variant_label",
    "select_variant",
    "detection_window",
    "signature_text",
    "mdf_text",
]


VARIANT = ["design", "onset", "persistence", "disturbance", "threshold_scale", "variant"]


MDF_BY = [
    "design",
    "fault_type",
    "fault_sensor",
    "onset",
    "persistence",
    "disturbance",
    "threshold_scale",
    "variant",
    "detector",
]


class ReportContext(NamedTuple):
    """What the sections of report.md read (:meth:`of`): the run, its sensors, the GOS's cell metrics, their
    lookup, the evaluable flights a cell needs for a rate and the variant keys that vary."""

    run: Any
    sensors: Sequence[str]
    metrics: pd.DataFrame
    look: dict
    need: int
    varying: list[str]

    @classmethod
    def of(cls, run: Any, sensors: Sequence[str], metrics: pd.DataFrame, aucs: pd.DataFrame) -> ReportContext:
        """The context of ``run``'s report from its cell metrics and ROC rows (``aucs``, in the lookup too)."""
        look = cell_lookup(pd.concat([metrics, aucs], ignore_index=True) if len(aucs) else metrics)
        variants = variants_of(metrics)
        varying = [k for k in VARIANT if len({str(v[k]) for v in variants}) > 1]
        return cls(run, sensors, metrics, look, min_valid(run.spec), varying)


def fault_rows(sensors: Sequence[str], table: pd.DataFrame) -> list[tuple[int, str]]:
    """The fault targets a report lists, as ``(code, name)``: every sensor of the design, then the IMU's
    channels (:data:`lpvjax.sim.faults.IMU_TARGETS`) that a cell of ``table`` (with ``fault_sensor``) faults."""
    codes = set(table["fault_sensor"].astype(int)) if "fault_sensor" in table.columns else set()
    p = len(sensors)
    extra = [p + j for j in range(len(IMU_TARGETS)) if p + j in codes]
    return [(k, target_name(k, sensors)) for k in list(range(p)) + extra]


def as_panels(panels: Sequence) -> list[tuple[int, str]]:
    """``(code, name)`` panels of a per-sensor figure (:func:`fault_rows`), or the sensor names alone (their index
    the code)."""
    return [(i, str(x)) if isinstance(x, str) else (int(x[0]), str(x[1])) for i, x in enumerate(panels)]


def md_table(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    """A GitHub-markdown table (no extra dependency)."""

    def fmt(x):
        if isinstance(x, (float, np.floating)):
            return "" if math.isnan(x) else format(float(x), floatfmt)
        return str(x).replace("|", "\\|")

    cols = [str(c).replace("|", "\\|") for c in df.columns]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        out.append("| " + " | ".join(fmt(x) for x in r.tolist()) + " |")
    return "\n".join(out)


def ci_text(v, lo, hi, pct=True) -> str:
    """An estimate with its interval, ``"12.3 % [8.1, 17.0]"`` (``pct``: as a percentage, else ``.3g``);
    ``"–"`` without an estimate, ``"(no interval)"`` after it when both bounds are NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(lo, float) and isinstance(hi, float) and math.isnan(lo) and math.isnan(hi):
        return (f"{100 * v:.1f} %" if pct else f"{v:.3g}") + " (no interval)"
    if pct:
        return f"{100 * v:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
    return f"{v:.3g} [{lo:.3g}, {hi:.3g}]"


def min_valid(spec: Any) -> int:
    """Fewest evaluable flights (valid, not pre-alarmed) a faulty cell needs before its rates are reported:
    the number with which the detection claim could be supported at all (every flight detected;
    :func:`lpvjax.evaluate.decisions.metrics.claim_min_n`, 52 for 0.95 at 95 % Wilson), at least 10.  A sweep with
    fewer realizations per point than that can support no claim; its cells need half of their flights."""
    claim = M.claim_min_n(spec.detection_target, spec.level, spec.method)
    return max(10, claim if spec.n >= claim else int(math.ceil(spec.n / 2)))


def key_value(x):
    """A cell key's value as the lookups hold it: NaN (an unset variant key) as ``"nan"``, so that it matches."""
    return "nan" if isinstance(x, float) and math.isnan(x) else x


def cell_key(r) -> tuple:
    """The cell key of the metrics row ``r`` (a Series): its :data:`CELL_KEYS` values, as :func:`cell_lookup`
    holds them."""
    return tuple(key_value(r[c]) for c in CELL_KEYS)


def cell_lookup(metrics: pd.DataFrame) -> dict:
    """cell key (CELL_KEYS order, NaN as "nan") -> metric -> row (namedtuple)."""
    out: dict = {}
    for r in metrics.itertuples(index=False):
        out.setdefault(tuple(key_value(getattr(r, c)) for c in CELL_KEYS), {})[r.metric] = r
    return out


def variants_of(metrics: pd.DataFrame) -> list[dict]:
    """The distinct variants (:data:`VARIANT` key -> value) of the faulty cells of ``metrics``, in order."""
    var = metrics[metrics["fault_sensor"] >= 0][VARIANT].drop_duplicates()
    return [dict(zip(VARIANT, r)) for r in var.itertuples(index=False)]


UNITS_OF_VARIANT = {"onset": "s", "disturbance": "", "threshold_scale": "×", "persistence": "samples"}


def variant_label(v: dict, varying: Sequence[str]) -> str:
    """The variant ``v`` in words, by its keys that vary (``"onset 5 s, persistence 3 samples"``; NaN: default)."""
    parts = []
    for k in varying:
        x = v[k]
        if isinstance(x, float) and math.isnan(x):
            x = "default"
        u = UNITS_OF_VARIANT.get(k, "")
        parts.append(f"{k} {x:g}{' ' + u if u else ''}" if isinstance(x, float) else f"{k} {x}")
    return ", ".join(parts)


def select_variant(df: pd.DataFrame, v: dict, keys=VARIANT) -> pd.DataFrame:
    """The rows of ``df`` of the variant ``v``: equal on each of ``keys`` (NaN equal to NaN)."""
    sel = np.ones(len(df), bool)
    for k in keys:
        sel &= same_value(df[k], v[k]).to_numpy()
    return df.loc[sel]


def detection_window(decided: pd.DataFrame, after_end: float) -> float:
    """Length (s) of the detection window of the faulty flights: up to the fault's end (+ after_end) or T."""
    f = decided[decided["fault_sensor"] >= 0]
    if f.empty:
        return math.nan
    on = f["onset"].to_numpy(float)
    end = f["end"].to_numpy(float) if "end" in f else np.full(len(f), np.inf)
    hz = f["horizon"].to_numpy(float) if "horizon" in f else np.full(len(f), np.nan)
    stop = np.where(np.isfinite(end), end + after_end, hz)
    return float(np.nanmedian(stop - on))


def signature_text(sig: str, sensors: Sequence[str]) -> str:
    """An alarm signature (``"0101"``: residual k fired where character k is ``"1"``) as the set of the
    residuals' labels, ``"{x, z}"``."""
    fired = [residual_label(k, sensors) for k, b in enumerate(sig) if b == "1"]
    return "{" + ", ".join(fired) + "}" if fired else "{}"


def mdf_text(r, unit: str) -> str:
    """A minimum detectable fault (an MDF row: ``status``, ``mdf`` and its bounds, the grid's ends) in words."""

    def b(x):
        if math.isinf(x):
            return "beyond the grid"
        if x == 0:
            return "below the grid"
        return f"{x:.3g}"

    if r["status"] == "fitted":
        return f"{r['mdf']:.3g} {unit} [{b(r['mdf_lo'])}, {b(r['mdf_hi'])}]"
    if r["status"] == "above grid":
        return f"not reached up to {r['max_magnitude']:g} {unit}"
    if r["status"] == "below grid":
        return f"at or below {r['min_magnitude']:g} {unit}"
    if r["status"] == "between grid points":
        return f"{r['mdf_lo']:g}–{r['mdf_hi']:g} {unit} (the rates jump between these grid points)"
    return r["status"]
