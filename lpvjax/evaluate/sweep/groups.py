"""A sweep point's table, and points that differ only in ``detector`` flown once (one task for the group).

:func:`compute_point` simulates one point and decides its flights (:func:`point_table`).  Points equal but for
their detector fly the same flights (common random numbers); :func:`compute_group` simulates those flights once
for every detector of the group (:func:`lpvjax.evaluate.decisions.points.simulate_points`: each detector's
result bit-identical to its own run) and returns each point's table, the same as :func:`compute_point` of it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ...choices import Detector, Rule
from ..decisions.baselines import baseline_decisions, detection_incidence
from ..decisions.isolation import ORACLE_COLUMN, decide, decision_arrays, flight_table
from ..decisions.points import Point, detectors_runner, simulate_point
from ..decisions.roc import scores
from .engines import Job
from .spec import SweepSpec

__all__ = ["PointInputs", "point_table", "compute_point", "compute_group", "group_key", "group_jobs"]


@dataclasses.dataclass(frozen=True)
class PointInputs:
    """What a sweep point's flights are simulated and decided with: the arguments :func:`compute_point` gets
    (``SweepRun.point_inputs``, by point hash, for every point of the grid, simulated or read back).

    Attributes
    ----------
    point : Point
    thresholds : ndarray (p, J)
        The threshold columns its alarms are recorded at (column 0: the operating point).
    scenario : dict
        Its base scenario options (its variant's, with the spec's ``[fault]`` shape for a faulty point).
    rule_inputs : dict
        What the directional rule needs.
    runner_kw : dict
        The runner keywords (the supervisor's onset statistics, a baseline's calibration).
    """

    point: Point
    thresholds: np.ndarray
    scenario: dict
    rule_inputs: dict
    runner_kw: dict


def point_table(
    res: Any, point: Point, design: Any, thr: np.ndarray, spec: SweepSpec, phash: str, rule_inputs: dict
) -> pd.DataFrame:
    gos = point.detector == Detector.GOS
    # a baseline detector: detection on any of its statistics (an all-ones incidence), isolation by its textbook
    # reading (lpvjax.evaluate.decisions.baselines); its statistics have no fault directions, so the GOS's rules do not apply
    inc = detection_incidence(point.detector, design.incidence)
    if gos:
        dec = decide(
            res,
            0,
            incidence=inc,
            window=spec.window,
            after_end=spec.after_end,
            rule=spec.rules[0],
            **rule_inputs,
        )
    else:
        dec = baseline_decisions(res, point.detector, design.incidence, spec.window, spec.after_end)
    d = flight_table(res, dec)
    for rule in (
        spec.rules[1:] if gos else []
    ):  # the same flights decided by the other rules (compared pairwise)
        d[f"isolated_{rule}"] = decide(
            res, 0, incidence=inc, window=spec.window, after_end=spec.after_end, rule=rule, **rule_inputs
        )["isolated"].to_numpy()
    if (
        gos and Rule.DIRECTIONAL in spec.rules
    ):  # the directional rule anchored at the true onset (a reference, not a bound)
        d[ORACLE_COLUMN] = decide(
            res,
            0,
            incidence=inc,
            window=spec.window,
            after_end=spec.after_end,
            rule=Rule.DIRECTIONAL,
            anchor="onset",
            **rule_inputs,
        )["isolated"].to_numpy()
    s_pre, s_post = scores(res, thr[:, 0])
    d["score_pre"] = s_pre
    d["score_post"] = s_post
    first_pre = np.asarray(res.alarms.first_pre, float)  # (N, p, J)
    first_post = np.asarray(res.alarms.first_post, float)
    ok = (d["status"] == "ok").to_numpy()
    for j in range(first_pre.shape[2]):
        a = decision_arrays(
            res.table, first_pre[:, :, j], first_post[:, :, j], inc, spec.window, spec.after_end
        )
        # false alarm: [eval_start, onset) for faulty flights, the whole [eval_start, T] for fault-free ones
        d[f"fa_c{j}"] = a["false_alarm"]
        d[f"det_c{j}"] = a[
            "detected"
        ]  # the detection rule (new alarm, responding residual, detection interval)
        # any alarm of any residual in [onset, T] (fault-free twins and faulty flights alike): the grid ROC
        d[f"post_c{j}"] = np.isfinite(first_post[:, :, j]).any(axis=1) & ok
    meta = getattr(res, "meta", {}) or {}
    for k, v in point.key().items():
        d[k] = v
    d["point_hash"] = phash
    d["eval_start"] = float(meta.get("eval_start", spec.scenario.get("eval_start", math.nan)))
    d["horizon"] = float(meta.get("horizon", spec.scenario.get("horizon", math.nan)))
    d["realizations_per_s"] = float(meta.get("realizations_per_s", math.nan))
    return d


def compute_point(
    design: Any,
    point: Point,
    spec: SweepSpec,
    thr: np.ndarray,
    scenario: dict,
    phash: str,
    rule_inputs: dict,
    runner: Callable | None = None,
    supervisor: dict | None = None,
) -> tuple[pd.DataFrame, float]:
    """Simulate one sweep point and decide its flights: its point table and the seconds spent compiling.

    The task of either engine (module level, picklable arguments: a Dask worker runs it as it is).

    Parameters
    ----------
    design : Design
    point : Point
    spec : SweepSpec
        The sweep (``n``, ``seed``, decision window and rules).
    thr : ndarray (p, J)
        Threshold columns.
    scenario : dict
        The point's base scenario options (its variant's).
    phash : str
        The point's hash (a column of the table; the point file's name).
    rule_inputs : dict
        What the directional rule needs (``lpvjax.evaluate.run._rule_inputs``).
    runner : callable, optional
        Replaces :func:`lpvjax.evaluate.decisions.points.simulate_point`.
    supervisor : dict, optional
        ``{"onset_noise": (mean, std)}`` for a variant that reconfigures (``lpvjax.evaluate.run._supervisor_inputs``).
    """
    res = (runner or simulate_point)(
        design, point, spec.point_n(point), spec.seed, thr, scenario, **(supervisor or {})
    )
    tab = point_table(res, point, design, thr, spec, phash, rule_inputs)
    return tab, float((getattr(res, "meta", None) or {}).get("compile_s") or 0.0)


def group_key(point: Point) -> Point:
    """What the points of a group share: the point less its detector."""
    return dataclasses.replace(point, detector=Detector.GOS)


def compute_group(
    design: Any,
    points: Sequence[Point],
    spec: SweepSpec,
    thrs: Sequence[np.ndarray],
    scenario: dict,
    phashes: Sequence[str],
    rule_inputs: Sequence[dict],
    runner: Callable | None = None,
    calibration: dict | None = None,
) -> list[tuple[pd.DataFrame, float]]:
    """:func:`compute_point` of every point of a group (equal but for ``detector``), on one set of flights.

    The task of either engine, as :func:`compute_point`.  A runner without a one-pass counterpart
    (:func:`~lpvjax.evaluate.decisions.points.detectors_runner`) runs the points one by one.  The seconds spent
    compiling count for the first point.

    Parameters
    ----------
    points, thrs, phashes, rule_inputs : sequences
        Per point: the point, its threshold columns, its hash, the directional rule's inputs.
    calibration : dict, optional
        The baselines' calibration (runner keyword ``calibration`` of their points).
    """
    multi = detectors_runner(runner or simulate_point)
    if multi is None:
        return [
            compute_point(
                design,
                pt,
                spec,
                thr,
                scenario,
                ph,
                ri,
                runner,
                {"calibration": calibration} if pt.detector != Detector.GOS else None,
            )
            for pt, thr, ph, ri in zip(points, thrs, phashes, rule_inputs)
        ]
    results = multi(
        design,
        list(points),
        spec.point_n(points[0]),
        spec.seed,
        list(thrs),
        scenario,
        calibration=calibration,
    )
    compile_s = float((getattr(results[0], "meta", None) or {}).get("compile_s") or 0.0)
    return [
        (point_table(res, pt, design, thr, spec, ph, ri), compile_s if i == 0 else 0.0)
        for i, (res, pt, thr, ph, ri) in enumerate(zip(results, points, thrs, phashes, rule_inputs))
    ]


def group_jobs(jobs: Sequence[Job]) -> list[Job]:
    """The :func:`compute_point` jobs of points that differ only in ``detector`` merged into one
    :func:`compute_group` job each (``Job.members``: the points it writes); the others as they are.

    A point of a loop with the on-line supervisor (runner keyword ``onset_noise``) stays alone: its loop runs the
    GOS only.  Points whose baselines have different calibrations are not merged.
    """
    groups: dict[Any, list[Job]] = {}
    for job in jobs:
        design, pt, _, _, scen, _, _, run, kw = job.args
        if job.fn is not compute_point or set(kw) - {"calibration"}:
            groups[("alone", job.key)] = [job]
            continue
        groups.setdefault((design, group_key(pt), repr(scen)), []).append(job)
    out = []
    for members in groups.values():
        by_cal: dict[str, list[Job]] = {}
        for job in members:  # the GOS joins the group of the first calibration
            by_cal.setdefault(repr(job.args[8].get("calibration")), []).append(job)
        gos = by_cal.pop(repr(None), [])
        sets = list(by_cal.values()) or [[]]
        sets[0] = gos + sets[0]
        for js in sets:
            out.append(js[0] if len(js) == 1 else _merged(js))
    return sorted(out, key=lambda j: j.index)


def _merged(js: Sequence[Job]) -> Job:
    """One :func:`compute_group` job for the :func:`compute_point` jobs ``js`` (one group)."""
    design, _, spec, _, scen, _, _, run, _ = js[0].args
    cal = next((j.args[8]["calibration"] for j in js if "calibration" in j.args[8]), None)
    args = (
        design,
        [j.args[1] for j in js],
        spec,
        [j.args[3] for j in js],
        scen,
        [j.args[5] for j in js],
        [j.args[6] for j in js],
        run,
        cal,
    )
    return Job(
        key=f"{js[0].key}-{len(js)}",
        fn=compute_group,
        args=args,
        index=js[0].index,
        label=" + ".join([js[0].label] + [j.args[1].detector for j in js[1:]]),
        members=tuple((j.key, j.index, j.label) for j in js),
    )
