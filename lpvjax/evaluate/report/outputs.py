"""Sweep outputs: results.parquet, summary.csv, figures (PNG, and PDF on request), a self-contained report.md
and report.html.

The outputs are written as one set, only after all points have finished (:func:`lpvjax.io.output_set`):
into ``OUT/.staging-<id>/`` first, then renamed into place, ``OUT/manifest.json`` (the hash of every file)
last.  A failing or interrupted run therefore never leaves a mix of new tables and an old report: the
previous set stays as it was, or the interrupted renaming is completed by the next run.

What the report never hides: every rate table carries the cell's diverged rate; a cell
with fewer evaluable flights than the detection claim needs (:func:`min_valid`) is shown as "n/a", never
as a rate, and no minimum detectable fault rests on it; signed magnitudes stay apart; the claim verdicts
add up to the cells; mis-isolations have their own column and the residuals that fired are tabulated.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import matplotlib
import numpy as np
import pandas as pd

from ...choices import Detector, FaultType, FigureFormat, values
from ...io import (
    MANIFEST,
    atomic_write_bytes,
    atomic_write_table,
    atomic_write_text,
    check_manifest,
    code_fingerprint,
    file_sha256,
    output_set,
    to_json,
    versions,
)
from ...sim.faults import target_name
from ..decisions import metrics as M
from ..decisions.isolation import ORACLE_METRIC, decision_label
from ..decisions.mdf import minimum_detectable
from ..decisions.points import CELL_KEYS, SWEEP_DTYPE
from ..decisions.roc import roc_tables
from ..sweep.spec import POINT_LAYOUT
from . import plots, render
from .baselines import baselines_report
from .common import (
    MDF_BY,
    key_value,
    md_table,
    min_valid,
)
from .designs import design_section, insert_section
from .html import write_report_html
from .plots import magnitude_unit
from .sweep_figures import frontier_figures, write_figures
from .text import report_markdown
from .views import engineer_views

__all__ = ["write_sweep_outputs", "md_table", "min_valid"]


def sweep_meta(run: Any, figure_formats: Sequence[str] = ()) -> dict:
    """What the manifest of ``run``'s output set records besides its files: the spec and its hash, the seed,
    the point files, the designs, the thresholds file, the versions, the figure formats and the package code."""
    meta = {
        "what": "lpvjax sweep outputs: tables, figures and report.md of one run",
        "spec": run.spec.name,
        "spec_hash": run.spec.config_hash(),
        "layout": POINT_LAYOUT,
        "seed": run.spec.seed,
        "n": run.spec.n,
        "versions": versions(),
        "dtype": getattr(run.spec, "dtype", SWEEP_DTYPE),
        # the point files of this report (compare reads these, not others a --force left in points/), and
        # what the flights were (compare --agreement pairs only sweeps of one spec)
        "points": _point_hashes(getattr(run, "decided", None)),
        "config": {k: v for k, v in run.spec.config().items() if k != "source"},
        # what drew the report: a report of other code or other formats is never taken as current
        "report_code": {"lpvjax_sha256": code_fingerprint(), "matplotlib": matplotlib.__version__},
        "figure_formats": [str(f) for f in _formats(figure_formats)],
    }
    if getattr(run, "design_records", None):  # each design's config, cache key, path, hash, status
        meta["designs"] = list(run.design_records.values())  # in the spec's order: the first is the reference
    if run.spec.threshold_file is not None:  # its path is in the spec hash, its contents are not
        meta["threshold_file_sha256"] = file_sha256(run.spec.threshold_file)
    return meta


def _formats(figure_formats: Sequence[str]) -> tuple[FigureFormat, ...]:
    with plots.figure_formats(figure_formats) as chosen:
        return chosen


def current_outputs(run: Any, figure_formats: Sequence[str] = ()) -> list[Path] | None:
    """The files of the output set in ``run.out`` when it is current, else ``None``.

    Current: its manifest records exactly :func:`sweep_meta` of ``run`` (the same points, spec, designs,
    thresholds file, versions, figure formats and package code) and every file of the set is intact
    (:func:`lpvjax.io.check_manifest`).  Writing it again would give the same report.
    """
    out = Path(run.out)
    try:
        man = json.loads((out / MANIFEST).read_text())
        if not isinstance(man, dict) or not isinstance(man.get("files"), dict):
            return None
        recorded = {k: v for k, v in man.items() if k != "files"}
        if to_json(_as_compared(recorded)) != to_json(_as_compared(sweep_meta(run, figure_formats))):
            return None
        if check_manifest(out):
            return None
    except (OSError, ValueError, TypeError, AttributeError, KeyError):
        return None
    return [out / f for f in man["files"]] + [out / MANIFEST]


def _as_compared(meta: dict) -> dict:
    """``meta`` as :func:`current_outputs` compares it: a design's folder without how this run came by it
    (``"design (synthesized by this run)"`` and ``"design"`` are the same design folder)."""
    designs = meta.get("designs")
    if not isinstance(designs, list):
        return meta
    same = [
        (d | {"path": d["path"].partition(" (")[0]})
        if isinstance(d, dict) and isinstance(d.get("path"), str)
        else d
        for d in designs
    ]
    return meta | {"designs": same}


def write_sweep_outputs(run: Any, sensors: Sequence[str], figure_formats: Sequence[str] = ()) -> list[Path]:
    """Write every sweep output for a finished :class:`lpvjax.evaluate.run.SweepRun`, as one set.

    Parameters
    ----------
    figure_formats : sequence of str
        Formats of the figures besides PNG (:class:`lpvjax.choices.FigureFormat`).

    Returns
    -------
    list of Path
        The files in ``run.out``, ``manifest.json`` last.
    """
    meta = sweep_meta(run, figure_formats)
    with (
        output_set(run.out, meta) as staging,
        plots.figure_formats(figure_formats),
        render.rendering(atomic_write_bytes),  # figures drawn by worker processes meanwhile
    ):
        files = _write_outputs(run, sensors, staging)
    return [run.out / f.relative_to(staging) for f in files] + [run.out / MANIFEST]


def _point_hashes(decided: pd.DataFrame | None) -> list[str]:
    """The point files a report is of (their hashes, sorted): the manifest's ``points``."""
    if decided is None or "point_hash" not in decided:
        return []
    return sorted({str(h) for h in decided["point_hash"]})


def _write_outputs(run: Any, sensors: Sequence[str], out: Path) -> list[Path]:
    """Write the outputs of ``run`` into the folder ``out``."""
    spec = run.spec
    files: list[Path] = []
    need = min_valid(spec)
    curves, aucs = roc_tables(run.decided)
    conf, mdf, claims = _write_tables(run, sensors, aucs, need, out, files)
    # the tables above hold every detector; the figures and the report's sections describe the GOS, and the
    # baseline detectors are compared with it in a section of their own (lpvjax.evaluate.decisions.baselines)
    extra, headline = baselines_report(run, sensors, spec, mdf)
    headline = list(headline) + [  # the baselines' start-up warnings (the GOS's: section Thresholds)
        f"- **Start-up transient** in the tuning flights of `{key}` ({th.get('detector')}): {th['startup_warning']}"
        for key, th in run.thresholds.items()
        if th.get("startup_warning") and th.get("detector", Detector.GOS) != Detector.GOS
    ]
    others = run.metrics.iloc[0:0]
    if "detector" in run.decided and (run.decided["detector"] != Detector.GOS).any():
        others = run.metrics[
            run.metrics["detector"] != Detector.GOS
        ]  # overlaid on the GOS's detection figure
        run, mdf, claims, aucs, conf, curves = _gos_only(run, mdf, claims, aucs, conf, curves)
    figs = write_figures(run, sensors, curves, aucs, conf, need, out / "figures", files, others, mdf)
    figs += frontier_figures(run, sensors, mdf, out / "figures", files)
    views = engineer_views(run, sensors, mdf, out / "figures", files)  # one flight, the design: first
    text = report_markdown(
        run, sensors, run.metrics, mdf, claims, aucs, views.figures + figs, extra, headline, others
    )
    text = views.insert(text)
    dlines, dtables = design_section(run, sensors, mdf)  # several designs: which isolates best (same flights)
    text = insert_section(text, dlines)
    notes = [f"- **Note:** {th['design_note']}." for th in run.thresholds.values() if th.get("design_note")]
    if notes and "## Thresholds\n" in text:  # thresholds of another design (a warning on stderr too)
        text = text.replace(
            "## Thresholds\n", "## Thresholds\n\n" + "\n".join(dict.fromkeys(notes)) + "\n", 1
        )
    for fname, t in dtables.items():
        atomic_write_table(out / fname, t)
        files.append(out / fname)
    atomic_write_text(out / "report.md", text)
    files.append(out / "report.md")
    render.wait()  # every figure in its file: the page embeds them
    files.append(write_report_html(text, out / "report.html"))  # the same text as one page, figures inline
    return files


def _write_tables(
    run: Any, sensors: Sequence[str], aucs: pd.DataFrame, need: int, out: Path, files: list[Path]
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Write results.parquet, summary.csv, confusion.csv, mdf.csv and claims.csv (every detector) into ``out``;
    return the confusion counts, the minimum detectable faults and the claims."""
    spec, decided, metrics = run.spec, run.decided, run.metrics
    results = pd.concat([metrics, aucs], ignore_index=True) if len(aucs) else metrics
    hashes = decided[CELL_KEYS + ["point_hash"]].drop_duplicates(subset=CELL_KEYS)
    results = results.merge(hashes, on=CELL_KEYS, how="left")
    atomic_write_table(out / "results.parquet", with_sensor_names(results, sensors))
    atomic_write_table(
        out / "summary.csv", with_sensor_names(_summary_table(results, metrics, sensors, need), sensors)
    )
    conf = M.confusion(
        decided,
        by=[
            "design",
            "fault_type",
            "magnitude",
            "persistence",
            "disturbance",
            "threshold_scale",
            "onset",
            "variant",
        ]
        + (["detector"] if "detector" in decided else []),
        n_sensors=len(sensors),
    )
    named = conf.assign(
        true_sensor=[target_name(k, sensors) for k in conf["true"]],
        decided_as=[("diverged" if c == M.LOST else decision_label(c, sensors)) for c in conf["decided"]],
    )
    atomic_write_table(out / "confusion.csv", named)
    mdf = _mdf_table(metrics, spec, sensors, need)
    atomic_write_table(out / "mdf.csv", mdf)
    claims = M.claims(
        metrics,
        CELL_KEYS,
        spec.detection_target,
        spec.far if spec.threshold_file is None else None,
        spec.level,
        spec.method,
        min_n=need,
    )
    atomic_write_table(out / "claims.csv", with_sensor_names(claims, sensors))
    files += [out / f for f in ("results.parquet", "summary.csv", "confusion.csv", "mdf.csv", "claims.csv")]
    return conf, mdf, claims


def with_sensor_names(t: pd.DataFrame, sensors: Sequence[str]) -> pd.DataFrame:
    """``t`` with a ``sensor`` column (x, y, z, psi, none) right after its ``fault_sensor`` code."""
    if "fault_sensor" not in t.columns or "sensor" in t.columns:
        return t
    t = t.copy()
    at = cast(int, t.columns.get_loc("fault_sensor"))  # a unique column: its position
    t.insert(at + 1, "sensor", [target_name(k, sensors) for k in t["fault_sensor"]])
    return t


def _summary_table(
    results: pd.DataFrame, metrics: pd.DataFrame, sensors: Sequence[str], need: int
) -> pd.DataFrame:
    """summary.csv: one row per cell, its rates hidden where it has too few evaluable flights."""
    summary = M.wide(
        results,
        CELL_KEYS,
        [
            "n_total",
            "n_valid",
            "n_diverged",
            "n_nonfinite",
            "n_pre_alarmed",
            "diverged_rate",
            "lost_control_rate",
            "detection_rate",
            "other_alarm_rate",
            "false_alarm_rate",
            "false_alarm_flights_per_hour",
            "isolation_accuracy",
            "unknown_rate",
            "misisolation_rate",
            ORACLE_METRIC,
            "delay_median",
            "delay_p90",
            "auc",
        ],
    )
    # a faulty cell with too few evaluable flights carries no rate (only its counts and diverged rate)
    det_n: dict[tuple[Any, ...], Any] = {  # the cells' evaluable flights
        tuple(key_value(getattr(r, c)) for c in CELL_KEYS): r.n
        for r in metrics[metrics["metric"] == "detection_rate"].itertuples(index=False)
    }
    enough = [
        (r["fault_sensor"] < 0) or det_n.get(tuple(key_value(r[c]) for c in CELL_KEYS), 0) >= need
        for _, r in summary.iterrows()
    ]
    summary.insert(len(CELL_KEYS), "enough_valid", enough)
    summary.insert(
        CELL_KEYS.index("magnitude") + 1,
        "unit",
        [
            "" if k < 0 else magnitude_unit(target_name(int(k), sensors), t)
            for k, t in zip(summary["fault_sensor"], summary["fault_type"])
        ],
    )
    hide = [
        c
        for c in summary.columns
        if c.split("_lo")[0].split("_hi")[0]
        in (
            "detection_rate",
            "other_alarm_rate",
            "isolation_accuracy",
            "unknown_rate",
            "misisolation_rate",
            ORACLE_METRIC,
            "delay_median",
            "delay_p90",
            "auc",
        )
    ]
    summary.loc[~summary["enough_valid"], hide] = np.nan
    return summary


def _mdf_table(metrics: pd.DataFrame, spec: Any, sensors: Sequence[str], need: int) -> pd.DataFrame:
    """mdf.csv: the minimum detectable fault per design, fault type, sensor (and the other cell keys)."""
    sized = [
        t for t in metrics["fault_type"].unique() if t in values(FaultType) and FaultType(t).has_magnitude
    ]
    det_cells = metrics[
        (metrics["metric"] == "detection_rate")
        & (metrics["fault_sensor"] >= 0)
        & metrics["fault_type"].isin(sized)
    ].rename(columns={"count": "detected"})  # a fault without a size (stuck) has no minimum detectable size
    mdf = minimum_detectable(
        det_cells, spec.detection_target, by=MDF_BY, level=spec.level, min_n=need, seed=spec.seed
    )
    if len(mdf):
        mdf.insert(3, "sensor", [target_name(int(k), sensors) for k in mdf["fault_sensor"]])
        mdf.insert(4, "unit", [magnitude_unit(s_, t) for s_, t in zip(mdf["sensor"], mdf["fault_type"])])
    return mdf


def _gos_only(
    run: Any,
    mdf: pd.DataFrame,
    claims: pd.DataFrame,
    aucs: pd.DataFrame,
    conf: pd.DataFrame,
    curves: pd.DataFrame,
) -> tuple:
    """The run and its tables restricted to the GOS (what the figures and the report's sections describe)."""
    gos = lambda t: t[t["detector"] == Detector.GOS] if "detector" in t else t  # noqa: E731
    decided, metrics, mdf, claims, aucs, conf = (
        gos(t) for t in (run.decided, run.metrics, mdf, claims, aucs, conf)
    )
    curves = gos(curves) if len(curves) else curves
    run = dataclasses.replace(
        run,
        decided=decided,
        metrics_table=metrics,
        thresholds={
            k: v for k, v in run.thresholds.items() if v.get("detector", Detector.GOS) == Detector.GOS
        },
    )
    return run, mdf, claims, aucs, conf, curves
