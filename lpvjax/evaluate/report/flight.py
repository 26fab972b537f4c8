"""One representative faulty flight of a sweep: its residuals against their thresholds over time.

The flight is chosen without looking at any trace (:func:`choose_flight`): the first sensor's positive-bias cell
(GOS, the report's reference loop) at the smallest grid magnitude whose detection rate reaches the spec's
``detection_target`` over enough evaluable flights, realization 0 of that cell.  It is flown again
(:func:`fly`) the way the sweep flew its point -- :func:`~lpvjax.evaluate.decisions.points.simulate_point` with
the point's recorded inputs (:class:`~lpvjax.evaluate.sweep.groups.PointInputs`: seed, thresholds, scenario,
rule inputs), or :func:`~lpvjax.evaluate.decisions.points.simulate_points` with its baselines when the sweep flew
them in one pass, with the traces of realization 0 (``traces=1``, the simulator's path of ``lpvjax simulate
--traces``) -- and decided by the sweep's own :func:`~lpvjax.evaluate.sweep.groups.point_table`.

The whole point is flown, not one realization: float32 rounding depends on the compiled batch shape (one
realization alone moves the residual peaks by about 1e-6 relative), and the point's own shape and pass give the
sweep's flights bit for bit, with the function the sweep compiled for them when its points ran in this process;
the extra flights cost well under a second.  The traced function compiles once (several seconds).  A sweep of a
stand-in runner (the tests' fake) has no such flight: the figure is left out, with the reason in the report.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ...choices import Detector, FaultType, Rule
from ...progress import ambient, reporting
from ...sim.faults import target_name
from ..decisions.isolation import decision_label
from ..decisions.points import simulate_point, simulate_points
from ..sweep.groups import group_key, point_table
from . import plots
from .common import VARIANT, min_valid, select_variant, variants_of
from .plots import fmt_magnitude, magnitude_unit, residual_label

__all__ = [
    "DECISION_COLUMNS",
    "FlightChoice",
    "Flight",
    "reference_variant",
    "choose_flight",
    "fly",
    "flight_figure",
    "plot_flight",
]

#: The columns of a flight's decision: what the figure marks, and what must equal the sweep's row.
DECISION_COLUMNS = (
    "status",
    "pre_alarmed",
    "detected",
    "detection_time",
    "detection_delay",
    "isolated",
    "signature",
)


@dataclasses.dataclass(frozen=True)
class FlightChoice:
    """The representative flight: its cell, its point and its row in the sweep's decided table."""

    point_hash: str
    inputs: Any  # PointInputs
    row: pd.Series  # the sweep's decided row of the flight
    rate: pd.Series  # the cell's detection-rate row (value, lo, hi, n)
    n_flights: int  # flights of the cell


@dataclasses.dataclass(frozen=True)
class Flight:
    """The representative flight flown again: its point's table (:func:`point_table`), the flight's decided row,
    its traces and alarms."""

    choice: FlightChoice
    table: pd.DataFrame
    decided: pd.Series
    traces: dict[str, np.ndarray]
    thresholds: np.ndarray  # (p,) operating thresholds of the flight
    first_alarms: np.ndarray  # (p,) each residual's first alarm after onset (s; inf: none)
    isolation_window: float  # seconds after the first alarm the isolation rule reads (0: not drawn)
    compile_s: float  # seconds compiling the point's batch (the traced function's compilation not included)
    wall_s: float  # seconds of the whole flight: simulation, traces and decisions

    @property
    def same_decision(self) -> bool:
        """Whether the flight's decision equals its row in the sweep's decided table."""
        return not _differences(self.decided, self.choice.row)


def _differences(a: pd.Series, b: pd.Series) -> list[str]:
    """The :data:`DECISION_COLUMNS` in which two decided rows differ (NaN equal to NaN)."""
    out = []
    for c in DECISION_COLUMNS:
        x, y = a.get(c), b.get(c)
        both_nan = isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)
        if not (both_nan or x == y):
            out.append(c)
    return out


def reference_variant(metrics: pd.DataFrame) -> dict | None:
    """The report's reference loop of the GOS: the first variant of its faulty cells at threshold scale 1 (else
    the first variant); ``None`` without a faulty cell."""
    m = metrics[metrics["detector"] == Detector.GOS] if "detector" in metrics else metrics
    vs = variants_of(m)
    if not vs:
        return None
    return next((v for v in vs if float(v["threshold_scale"]) == 1.0), vs[0])


def choose_flight(run: Any, sensors: list[str]) -> FlightChoice | str:
    """The representative flight of ``run`` (see the module doc), or why there is none (a phrase)."""
    spec, metrics, decided = run.spec, run.metrics, run.decided
    v = reference_variant(metrics)
    if v is None:
        return "the sweep has no faulty cell"
    s0 = sensors[0]
    det = metrics[
        (metrics["metric"] == "detection_rate")
        & (metrics["fault_type"] == FaultType.BIAS)
        & (metrics["fault_sensor"] == 0)
        & (metrics["magnitude"] > 0)
    ]
    if "detector" in det:
        det = det[det["detector"] == Detector.GOS]
    det = select_variant(det, v)
    if det.empty:
        return f"the sweep has no positive bias cell on {s0} (GOS)"
    need = min_valid(spec)
    ok = det[(det["n"] >= need) & (det["value"] >= spec.detection_target)].sort_values("magnitude")
    if ok.empty:
        return (
            f"no bias magnitude on {s0} reaches the detection target {spec.detection_target:g} over at least "
            f"{need} evaluable flights"
        )
    cell = ok.iloc[0]
    rows = decided[
        (decided["fault_type"] == FaultType.BIAS)
        & (decided["fault_sensor"] == 0)
        & (decided["magnitude"] == cell["magnitude"])
    ]
    if "detector" in rows:
        rows = rows[rows["detector"] == Detector.GOS]
    rows = select_variant(rows, v, VARIANT)
    first = rows[rows["realization"] == 0]
    if first.empty:
        return f"the cell bias {cell['magnitude']:g} on {s0} has no realization 0"
    row = first.iloc[0]
    inputs = (getattr(run, "point_inputs", None) or {}).get(str(row["point_hash"]))
    if inputs is None:
        return f"the inputs of the point of bias {cell['magnitude']:g} on {s0} are not recorded"
    return FlightChoice(str(row["point_hash"]), inputs, row, cell, len(rows))


def _is_simulator(runner: Any) -> bool:
    """Whether a sweep's point runner is the simulator, :func:`simulate_point` (keywords bound or not)."""
    if runner is simulate_point:
        return True
    return isinstance(runner, functools.partial) and runner.func is simulate_point


def _detector_group(run: Any, inp: Any) -> list[Any]:
    """The recorded points the sweep flew in one pass with the GOS point of ``inp`` (its baselines: equal but for
    the detector, same scenario; :func:`~lpvjax.evaluate.sweep.groups.group_jobs`), the GOS first; ``[inp]`` when
    it flew alone (a loop with the supervisor, no baselines)."""
    if set(inp.runner_kw):  # the supervisor's onset statistics: the GOS alone
        return [inp]
    key, scen = group_key(inp.point), repr(inp.scenario)
    others = [
        q
        for q in run.point_inputs.values()
        if q.point.detector != inp.point.detector
        and group_key(q.point) == key
        and repr(q.scenario) == scen
        and set(q.runner_kw) <= {"calibration"}
    ]
    cals = {repr(q.runner_kw.get("calibration")) for q in others}
    return [inp] + others if len(cals) == 1 else [inp]  # several calibrations: passes apart (group_jobs)


def fly(run: Any, choice: FlightChoice) -> Flight:
    """Fly the chosen flight's point again with the traces of realization 0 and decide it as the sweep did."""
    spec, inp = run.spec, choice.inputs
    pt = inp.point
    design = run.designs[pt.design]
    r = int(choice.row["realization"])
    t0 = time.perf_counter()
    group = _detector_group(run, inp)
    with reporting(ambient().replace(progress=False)):  # one point: no bar (its compile lines pass)
        if len(group) > 1:  # flown with its baselines, as the sweep flew it (the same compiled pass)
            cal = next((q.runner_kw["calibration"] for q in group if "calibration" in q.runner_kw), None)
            res = simulate_points(
                design,
                [q.point for q in group],
                spec.point_n(pt),
                spec.seed,
                [q.thresholds for q in group],
                inp.scenario,
                calibration=cal,
                dtype=spec.dtype,
                traces=r + 1,
            )[0]
        else:
            res = simulate_point(
                design,
                pt,
                spec.point_n(pt),
                spec.seed,
                inp.thresholds,
                inp.scenario,
                dtype=spec.dtype,
                traces=r + 1,
                **inp.runner_kw,
            )
    tab = point_table(res, pt, design, inp.thresholds, spec, choice.point_hash, inp.rule_inputs)
    assert res.traces is not None  # traces = r + 1
    traces = {
        k: (np.asarray(a)[r] if np.ndim(a) and k not in ("t", "w") else np.asarray(a))
        for k, a in res.traces.items()
    }
    first = np.asarray(res.alarms.first_post, float)[r, :, 0]
    meta = getattr(res, "meta", None) or {}
    return Flight(
        choice=choice,
        table=tab,
        decided=tab[tab["realization"] == r].iloc[0],
        traces=traces,
        thresholds=np.asarray(inp.thresholds, float)[:, 0],
        first_alarms=first,
        isolation_window=float(meta.get("early_window", 0.0)) if spec.rules[0] == Rule.DIRECTIONAL else 0.0,
        compile_s=float(meta.get("compile_s") or 0.0),
        wall_s=time.perf_counter() - t0,
    )


def _decision_text(d: pd.Series, sensors: list[str]) -> str:
    """A decided row in words: ``detected at 20.01 s (delay 0.01 s), isolated x (correct)``."""
    if d["status"] != "ok":
        return f"{d['status']} (no decision)"
    if bool(d.get("pre_alarmed", False)):
        return "pre-alarmed (a false alarm before onset: no decision counted)"
    if not bool(d["detected"]):
        return "not detected"
    iso = int(d["isolated"])
    verdict = "correct" if iso == int(d["fault_sensor"]) else "wrong"
    return (
        f"detected at {float(d['detection_time']):.2f} s (delay {float(d['detection_delay']):.3g} s), isolated "
        f"{decision_label(iso, sensors)} ({verdict})"
    )


def plot_flight(f: Flight, sensors: list[str], window: float, eval_start: float):
    """Residuals against thresholds: left the whole flight, right the decision window after onset; a bottom row
    with the fault signal."""
    tr, d = f.traces, f.decided
    t = np.asarray(tr["t"], float)
    r = np.asarray(tr["r"], float)  # (K, p)
    p = r.shape[1]
    onset = float(d["onset"])
    k_true = int(d["fault_sensor"])
    iso = int(d["isolated"]) if bool(d["detected"]) else -99
    t_alarm = float(d["detection_time"]) if bool(d["detected"]) else math.nan
    late = t_alarm if math.isfinite(t_alarm) else onset
    z0, z1 = onset - 0.5, max(onset + window, late + 0.5)
    fig, axs = plt.subplots(
        p + 1,
        2,
        figsize=(12.5, 1.75 * (p + 1) + 0.6),
        sharex="col",
        gridspec_kw={"width_ratios": [1.6, 1], "height_ratios": [1] * p + [0.8]},
    )
    evald = t >= eval_start
    zoom = (t >= z0) & (t <= z1)
    for k in range(p):
        lab = residual_label(k, sensors)
        for c, sel in ((0, evald), (1, zoom)):
            ax = axs[k, c]
            ax.plot(t, r[:, k], lw=0.8, color="tab:blue")
            ax.axhline(f.thresholds[k], color="tab:red", ls=":", lw=1.2)
            if math.isfinite(t_alarm):
                ax.axvline(t_alarm, color="tab:orange", lw=1.6)
            ax.axvline(onset, color="k", ls="--", lw=0.9, zorder=5)  # over the alarm at a zero delay
            if math.isfinite(f.first_alarms[k]):
                i = int(np.argmin(np.abs(t - f.first_alarms[k])))
                ax.plot([t[i]], [r[i, k]], "o", color="tab:red", ms=4, zorder=6)
            top = max(float(np.nanmax(r[sel, k])) if sel.any() else 0.0, float(f.thresholds[k]))
            ax.set_ylim(0.0, 1.15 * top)
            if c == 0:
                ax.axvspan(t[0], eval_start, color="0.9", zorder=0)
                ax.set_xlim(t[0], t[-1])
                note = (
                    f" (without the faulty sensor {sensors[k]}): should stay below its threshold"
                    if k == k_true
                    else f" (without {sensors[k]}): reacts to a fault on {sensors[k_true]}"
                )
                if k == iso:
                    note += f" — isolated sensor: {sensors[k]}"
                ax.set_ylabel(f"‖{lab}‖", fontsize=9)
                ax.set_title(f"{lab}{note}", fontsize=9, loc="left")
            else:
                ax.set_xlim(z0, z1)
                if f.isolation_window > 0 and math.isfinite(t_alarm):
                    ax.axvspan(t_alarm, t_alarm + f.isolation_window, color="tab:orange", alpha=0.2, lw=0)
        if k == iso:  # the isolated sensor's residual framed
            for c in (0, 1):
                for sp in axs[k, c].spines.values():
                    sp.set_edgecolor("tab:orange")
                    sp.set_linewidth(1.8)
    fsig = np.asarray(tr["f"], float)
    fsig = fsig[:, 0] if fsig.ndim == 2 else fsig
    unit = magnitude_unit(target_name(k_true, sensors), str(d["fault_type"])) if 0 <= k_true < p else ""
    for c in (0, 1):
        ax = axs[p, c]
        ax.plot(t, fsig, color="k", lw=1)
        if math.isfinite(t_alarm):
            ax.axvline(t_alarm, color="tab:orange", lw=1.6)
        ax.axvline(onset, color="k", ls="--", lw=0.9, zorder=5)
        ax.set_xlabel("t (s)")
    axs[p, 0].set_ylabel(f"fault ({unit})" if unit else "fault", fontsize=9)
    axs[p, 0].set_title(f"fault signal on {target_name(k_true, sensors)}", fontsize=9, loc="left")
    axs[0, 1].set_title(f"decision window: {z0:g} to {z1:g} s", fontsize=9, loc="left")
    mag = fmt_magnitude(float(d["magnitude"]), magnitude_unit(target_name(k_true, sensors)), signed=True)
    fig.suptitle(
        f"One faulty flight: {d['fault_type']} {mag} on {target_name(k_true, sensors)} from {onset:g} s — "
        f"{_decision_text(d, sensors)}",
        fontsize=11,
    )
    handles: list[Artist] = [
        Line2D([], [], color="tab:blue", lw=1, label="residual norm"),
        Line2D([], [], color="tab:red", ls=":", lw=1.2, label="tuned threshold τ"),
        Line2D(
            [], [], color="tab:red", marker="o", ls="", ms=4, label="the residual's first alarm after onset"
        ),
        Line2D([], [], color="k", ls="--", lw=0.9, label="fault onset"),
        Line2D([], [], color="tab:orange", lw=1.4, label="first alarm (detection)"),
    ]
    if f.isolation_window > 0:
        handles.append(
            Patch(color="tab:orange", alpha=0.2, label=f"the {f.isolation_window:g} s the isolation reads")
        )
    fig.legend(
        handles=handles,
        loc="upper center",
        ncol=len(handles),
        fontsize=8,
        bbox_to_anchor=(0.5, 0.955),
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig


def flight_figure(
    run: Any, sensors: list[str], figdir: Path, files: list[Path]
) -> tuple[list[tuple[str, str]], str, Flight | None]:
    """Draw ``figures/flight.png`` (appended to ``files``) for a sweep of the simulator.

    Returns
    -------
    figures : list of (caption, path)
        One entry, or none when the figure is left out.
    note : str
        Empty, or the report's line saying why the figure is left out.
    flight : Flight or None
    """
    choice = choose_flight(run, sensors)
    if isinstance(choice, str):
        return [], f"No representative faulty flight is drawn: {choice}.", None
    if not _is_simulator(getattr(run, "runner", None)):
        return (
            [],
            "No representative faulty flight is drawn: the sweep's flights did not come from the simulator (a "
            "stand-in point runner), so none can be flown again with its traces.",
            None,
        )
    spec = run.spec
    c = choice.row
    unit = magnitude_unit(sensors[0])
    ambient().say(
        f"report: flying the point of bias {fmt_magnitude(float(c['magnitude']), unit)} on {sensors[0]} again for "
        f"the traces of its realization {int(c['realization'])}"
    )
    f = fly(run, choice)
    ambient().say(f"report: the flight took {f.wall_s:.1f} s (its point's compilation {f.compile_s:.1f} s)")
    win = float(spec.window)
    eval_start = float(c.get("eval_start", spec.scenario.get("eval_start", 0.0)))
    fig = plot_flight(f, sensors, win, eval_start)
    files += plots.save_figure(fig, figdir / "flight")
    rate = choice.rate
    diff = _differences(f.decided, choice.row)
    same = (
        "the same as the sweep's row of this flight"
        if not diff
        else f"**differs from the sweep's row of this flight in {', '.join(diff)}**"
    )
    cap = (
        f"One representative faulty flight: bias {fmt_magnitude(float(c['magnitude']), unit)} on {sensors[0]} from "
        f"{float(c['onset']):g} s, realization {int(c['realization'])} of the cell's {choice.n_flights} flights "
        f"(seed {spec.seed}, the sweep's thresholds and decision rule) — the first sensor's bias cell at the "
        f"smallest grid magnitude whose detection rate ({100 * float(rate['value']):.1f} % "
        f"[{100 * float(rate['lo']):.1f}, {100 * float(rate['hi']):.1f}]) reaches the target "
        f"{spec.detection_target:g}. Each row: a residual's norm ‖r¬s‖ (the GOS member without sensor s; it "
        "stays quiet for a fault on s) against its tuned threshold (dotted); left the whole flight (grey: before "
        f"eval_start, not evaluated), right the {win:g} s decision window after onset; dashed: the fault onset; "
        "orange: the first alarm; red dots: each residual's first alarm after onset; the isolated sensor's "
        f"residual is framed. Decision: {_decision_text(f.decided, sensors)} — {same}"
    )
    return [(cap, "figures/flight.png")], "", f
