"""Agreement of two sweeps of the same spec and seeds, flight by flight and rate by rate (``lpvjax compare
--agreement``): e.g. a ``--dtype float32`` sweep against the float64 reference.

Per cell (:data:`~lpvjax.evaluate.decisions.points.CELL_KEYS` without the design path), the flights are paired
on their realization index and their decisions compared: ``detected``, ``isolated`` (the sensor decided, or
none) and ``pre_alarmed`` (a false alarm before the onset).  Per cell and metric of ``summary.csv`` with an
interval, the change of the metric is divided by the width of A's interval (``hi - lo``).  The criterion
``criterion_met``: at most ``max_disagree`` of all flights disagree on some decision and every rate moves by
at most ``max_shift`` of its interval width.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ConfigError
from ..decisions.points import CELL_KEYS
from .compare import load_run, sweep_manifest

__all__ = ["DECISIONS", "KEYS", "decision_disagreement", "rate_shifts", "agreement"]

#: The per-flight decisions compared.
DECISIONS = ("detected", "isolated", "pre_alarmed")
#: Cell keys of two sweeps' tables (the design path may differ between the folders).
KEYS = [k for k in CELL_KEYS if k != "design"]


def _keys(a: pd.DataFrame, b: pd.DataFrame) -> list[str]:
    """The cell keys two tables pair on: :data:`KEYS`, and the design when the sweeps have several (their
    ``[designs.<name>]`` names, the same in both folders); one design each may be at different paths."""
    keys = [k for k in KEYS if k in a]
    if "design" not in a or "design" not in b or (a["design"].nunique() <= 1 and b["design"].nunique() <= 1):
        return keys
    if set(a["design"]) != set(b["design"]):
        raise ConfigError(
            f"compare --agreement: the sweeps fly different designs ({sorted(set(a['design']))} vs "
            f"{sorted(set(b['design']))}): compare sweeps of the same spec"
        )
    return ["design", *keys]


def _key_frame(t: pd.DataFrame, cols: list[str], keys: list[str]) -> pd.DataFrame:
    t = t.copy()
    for k in keys:  # NaN keys (e.g. the default disturbance) must match in the merge
        if t[k].dtype.kind == "f":
            t[k] = t[k].fillna(-1e300)
    return t[keys + cols]


def decision_disagreement(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """Per cell: ``n`` paired flights and, per decision of :data:`DECISIONS` and for ``any``, the number of flights
    whose decision differs between the point tables ``a`` and ``b``.

    Raises
    ------
    ConfigError
        No flight pairs (not the same spec and seeds).
    """
    cols = ["realization", *DECISIONS]
    keys = _keys(a, b)
    m = _key_frame(a, cols, keys).merge(
        _key_frame(b, cols, keys), on=keys + ["realization"], suffixes=("_a", "_b")
    )
    if m.empty:
        raise ConfigError(
            "compare --agreement: no flight of A pairs with one of B (same cells and realizations)"
        )
    diff = {d: (m[f"{d}_a"].astype(str) != m[f"{d}_b"].astype(str)) for d in DECISIONS}
    out = m[keys].copy()
    for d in DECISIONS:
        out[d] = diff[d].astype(int)
    out["any"] = np.any(np.column_stack(list(diff.values())), axis=1).astype(int)
    out["n"] = 1
    return out.groupby(keys, dropna=False).sum().reset_index()


#: Relative difference under which two metric values count as the same (float32's resolution is 6e-8).
SAME_RTOL = 1e-6
#: Absolute difference (s) under which two delays count as the same: float32's resolution of times up to 128 s
#: is at most 7.6e-6 s (a thousandth of a 10 ms sample).
DELAY_ATOL = 1e-5


def rate_shifts(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """Per cell and metric with an interval in both summaries: ``value_a``, ``value_b``, ``width`` (A's ``hi - lo``)
    and ``shift`` (``|value_b - value_a| / width``; 0 when both are equal to float32 resolution, ``inf`` for a
    larger change with zero width).

    Equal to float32 resolution counts as equal (relative :data:`SAME_RTOL`; for delays, absolute
    :data:`DELAY_ATOL` seconds): a float32 sweep's delay is an alarm time less the onset in float32 (20.03 s less
    20 s gives 0.0299988 s), which over a zero-width interval (every flight the same delay) would otherwise read
    as an infinite shift."""
    metrics = [c[:-3] for c in a.columns if c.endswith("_lo") and f"{c[:-3]}_hi" in a and c[:-3] in b]
    keys = _keys(a, b)
    m = _key_frame(a, [c for k in metrics for c in (k, f"{k}_lo", f"{k}_hi")], keys).merge(
        _key_frame(b, metrics, keys), on=keys, suffixes=("_a", "_b")
    )
    rows = []
    for k in metrics:
        va, vb = m[f"{k}_a"].to_numpy(float), m[f"{k}_b"].to_numpy(float)
        width = (m[f"{k}_hi"] - m[f"{k}_lo"]).to_numpy(float)
        atol = DELAY_ATOL if k.startswith("delay") else 0.0
        same = np.isclose(va, vb, rtol=SAME_RTOL, atol=atol) | (np.isnan(va) & np.isnan(vb))
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(same, 0.0, np.abs(vb - va) / width)
        rows.append(m[keys].assign(metric=k, value_a=va, value_b=vb, width=width, shift=shift))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()


#: What makes the flights of a sweep (its manifest's spec ``config``): two sweeps are paired flight by flight only
#: when these agree (their precision, ``dtype``, is what the agreement measures).
FLIGHT_KEYS = ("n", "fault_free_n", "seed", "grid", "scenario", "fault", "variants", "window", "rules")


def check_same_flights(a: Path, b: Path) -> None:
    """Sweeps ``a`` and ``b`` flew the same flights: the same ``n``, seeds and grid (and what else makes a flight,
    :data:`FLIGHT_KEYS`) by their manifests (one-line ConfigError naming each difference)."""
    ma, mb = sweep_manifest(a) or {}, sweep_manifest(b) or {}
    ca, cb = ma.get("config"), mb.get("config")
    if isinstance(ca, dict) and isinstance(cb, dict):
        diff = [k for k in FLIGHT_KEYS if ca.get(k) != cb.get(k)]
        va, vb = ca, cb
    else:  # a manifest without the spec: what it records
        diff = [k for k in ("n", "seed") if k in ma and k in mb and ma[k] != mb[k]]
        va, vb = ma, mb
    if diff:
        said = "; ".join(f"{k} {_short(va.get(k))} vs {_short(vb.get(k))}" for k in diff)
        raise ConfigError(
            f"compare --agreement: A and B are sweeps of different specs ({said}): their flights do not pair; "
            "give two sweeps of one spec (only --dtype may differ)"
        )


def _short(v: Any) -> str:
    """A value as the message names it (at most 60 characters)."""
    text = json.dumps(v, sort_keys=True, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def agreement(a: str | Path, b: str | Path, max_disagree: float = 0.001, max_shift: float = 0.1) -> dict:
    """The agreement of sweep folders ``a`` (reference) and ``b``: per-cell tables and the overall figures.

    Returns
    -------
    dict
        ``cells`` (:func:`decision_disagreement`), ``rates`` (:func:`rate_shifts`), ``flights``,
        ``disagree`` (flights with any decision differing, and per decision), ``disagree_fraction``,
        ``max_shift`` per metric family (``rates``: metrics ending in ``_rate`` and ``isolation_accuracy``;
        ``delays``; ``other``), the worst cell of the rates, and ``criterion_met``.
    """
    pa, pb = Path(a), Path(b)
    for p in (pa, pb):
        if not (p / "summary.csv").exists():
            raise ConfigError(f"compare --agreement: {p} is not a finished sweep folder (summary.csv)")
    check_same_flights(pa, pb)
    cells = decision_disagreement(load_run(pa), load_run(pb))
    rates = rate_shifts(pd.read_csv(pa / "summary.csv"), pd.read_csv(pb / "summary.csv"))
    fam = np.where(
        rates["metric"].str.endswith("_rate") | (rates["metric"] == "isolation_accuracy"),
        "rates",
        np.where(rates["metric"].str.startswith("delay"), "delays", "other"),
    )
    flights = int(cells["n"].sum())
    worst = rates[fam == "rates"].sort_values("shift", ascending=False).head(1)
    res = {
        "cells": cells,
        "rates": rates,
        "flights": flights,
        "disagree": {d: int(cells[d].sum()) for d in (*DECISIONS, "any")},
        "disagree_fraction": float(cells["any"].sum()) / flights,
        "max_shift": {
            f: float(rates["shift"][fam == f].max()) for f in ("rates", "delays", "other") if (fam == f).any()
        },
        "worst_rate": worst.to_dict("records")[0] if len(worst) else None,
    }
    res["criterion_met"] = bool(
        res["disagree_fraction"] <= max_disagree and res["max_shift"].get("rates", 0.0) <= max_shift
    )
    return res
