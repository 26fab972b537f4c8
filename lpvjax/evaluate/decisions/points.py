"""One Monte Carlo grid point: what to simulate, and the single call into the simulator.

Everything that evaluates designs (``tune``, ``sweep``, ``compare``, ``paper``) goes through
:func:`simulate_point`, so the simulator's interface (:func:`lpvjax.sim.simulate`) is used in one place
only.  Tests inject a fake runner with the same signature (see :class:`Runner`).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from ...choices import Detector, Dtype, FaultType
from ...sim import BUILTIN, Scenario, SimOptions, SimResult, simulate, simulate_detectors

__all__ = [
    "Point",
    "Runner",
    "CELL_KEYS",
    "simulate_point",
    "simulate_points",
    "detectors_runner",
    "fault_free",
    "fault_free_twin",
    "point_scenario",
]

#: Columns that identify a sweep cell.
CELL_KEYS = [
    "design",
    "fault_type",
    "fault_sensor",
    "magnitude",
    "onset",
    "persistence",
    "disturbance",
    "threshold_scale",
    "variant",
    "detector",
]


@dataclasses.dataclass(frozen=True)
class Point:
    """One cell of a sweep grid (fault-free when ``fault_sensor < 0``).

    A fault-free point with a finite ``onset`` is a *twin*: its flights are split at ``onset`` (the
    scenario's ``split_at``) so that they are scored over the same post-onset window as the faulty
    points with that onset.  ``detector`` is the detection statistic (:mod:`lpvjax.sim.blocks.detector`): the
    GOS residuals, or a baseline scored on the same flights.
    """

    design: str = "default"
    fault_type: str = FaultType.BIAS
    fault_sensor: int = 0
    magnitude: float = 0.0
    onset: float = 20.0
    persistence: int = 1
    disturbance: float | None = None
    threshold_scale: float = 1.0
    variant: str = "default"
    detector: str = Detector.GOS

    def key(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if d["disturbance"] is None:
            d["disturbance"] = math.nan
        return d


#: Default precision of the sweeps' simulations (``--dtype``, recorded in every manifest): float32, which changed no
#: decision on the default and robustness sweeps (0 of 8352 and 0 of 103264 paired flights, docs/scaling.md).
SWEEP_DTYPE = Dtype.FLOAT32


def fault_free(p: Point) -> Point:
    """A fault-free point with no split: the whole evaluated flight is "pre" (threshold tuning)."""
    return dataclasses.replace(p, fault_type="none", fault_sensor=-1, magnitude=0.0, onset=math.inf)


def fault_free_twin(p: Point) -> Point:
    """The fault-free counterpart of a sweep point (same design, persistence, disturbance, thresholds), split
    at the point's onset ``t_on``: pre = ``[eval_start, t_on)``, post = ``[t_on, T]`` (the ROC negatives)."""
    return dataclasses.replace(p, fault_type="none", fault_sensor=-1, magnitude=0.0)


class Runner(Protocol):
    """Runs one point; ``onset_noise`` is passed (as a keyword) only to points whose scenario reconfigures,
    ``calibration`` only to points of a baseline detector, ``dtype`` only when the sweep's precision is not the
    default :data:`SWEEP_DTYPE` (:func:`simulate_point` always gets it)."""

    def __call__(
        self, design: Any, point: Point, n: int, seed: int, thresholds: np.ndarray, scenario: dict, **kw: Any
    ) -> SimResult: ...


def simulate_point(
    design: Any,
    point: Point,
    n: int,
    seed: int,
    thresholds: np.ndarray,
    scenario: dict | None = None,
    onset_noise: tuple | None = None,
    calibration: dict | None = None,
    dtype: str = SWEEP_DTYPE,
    traces: int = 0,
) -> SimResult:
    """Run ``n`` realizations of ``point`` with the real simulator.

    Parameters
    ----------
    design : Design
    point : Point
    n, seed : int
    thresholds : ndarray (p, J)
        Threshold columns to record alarms at.
    scenario : dict, optional
        Base scenario options (horizon, eval_start, ...), passed through.
    onset_noise : (mean, std), optional
        Fault-free onset statistics of the tuned thresholds, for the on-line supervisor of a scenario
        that reconfigures (``reconfigure``; column 0 of ``thresholds`` is its operating point).
    calibration : dict, optional
        A baseline detector's calibration (:func:`lpvjax.sim.blocks.detector.calibrate`).
    dtype : str
        Precision of the simulation (the sweep's ``--dtype``; default :data:`SWEEP_DTYPE`).
    traces : int
        Also record the full time series of the first ``traces`` realizations (``SimResult.traces``; the
        report's representative flight, :mod:`lpvjax.evaluate.report.flight`); the sweep's points record none.
    """
    scen = point_scenario(point, scenario)
    opts = SimOptions(
        n=n,
        seed=seed,
        persistence=int(point.persistence),
        dtype=dtype,
        detector=point.detector,
        traces=int(traces),
    )
    return simulate(
        design, scen, opts, thresholds=thresholds, onset_noise=onset_noise, calibration=calibration
    )


def simulate_points(
    design: Any,
    points: Sequence[Point],
    n: int,
    seed: int,
    thresholds: Sequence[np.ndarray],
    scenario: dict | None = None,
    calibration: dict | None = None,
    dtype: str = SWEEP_DTYPE,
    traces: int = 0,
) -> list[SimResult]:
    """:func:`simulate_point` of points that differ only in ``detector``, on ONE set of flights.

    Every result is bit-identical to :func:`simulate_point` of its point (:func:`lpvjax.sim.simulate_detectors`).

    Parameters
    ----------
    points : sequence of Point
        Equal but for ``detector`` (distinct).
    thresholds : sequence of ndarray (p, J)
        Per point, its threshold columns.
    calibration : dict, optional
        The baselines' calibration (the same for every baseline of the loop).
    traces : int
        As :func:`simulate_point` (every detector's result gets the traces).
    """
    base = dataclasses.replace(points[0], detector=Detector.GOS)
    if any(dataclasses.replace(p, detector=Detector.GOS) != base for p in points):
        raise ValueError("simulate_points: the points must differ only in their detector")
    opts = SimOptions(n=n, seed=seed, persistence=int(base.persistence), dtype=dtype, traces=int(traces))
    return simulate_detectors(
        design,
        point_scenario(base, scenario),
        opts,
        [p.detector for p in points],
        list(thresholds),
        calibration=calibration,
    )


def detectors_runner(run: Callable) -> Callable | None:
    """The one-pass counterpart (:func:`simulate_points`) of a point runner, or ``None`` when it has none.

    :func:`simulate_point` (possibly with keywords bound by :func:`functools.partial`) has one; another runner
    (a test's fake) has one when it carries it as its ``points`` attribute.
    """
    if run is simulate_point:
        return simulate_points
    if isinstance(run, functools.partial) and run.func is simulate_point and not run.args:
        return functools.partial(simulate_points, **run.keywords)
    return getattr(run, "points", None)


def point_scenario(point: Point, scenario: dict | None = None) -> Scenario:
    """The :class:`~lpvjax.sim.Scenario` that :func:`simulate_point` runs for ``point``
    (built-in ``fault-free`` base, overridden by ``scenario``, plus the point's fault, split and disturbance).

    Every point has one fault slot (an empty ``"none"`` slot when fault-free), so faulty points and their
    fault-free twins share one compiled shape.
    """
    base = copy.deepcopy(BUILTIN["fault-free"])
    sc = copy.deepcopy(dict(scenario or {}))
    fault = sc.pop("fault", {}) or {}
    for k, v in sc.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            base[k] = base[k] | v
        else:
            base[k] = v
    if point.disturbance is not None and not (
        isinstance(point.disturbance, float) and math.isnan(point.disturbance)
    ):
        base["disturbance"] = dict(base.get("disturbance", {})) | {"amplitude": float(point.disturbance)}
    if point.fault_sensor >= 0:
        f = {
            "type": point.fault_type,
            "sensor": int(point.fault_sensor),
            "onset": float(point.onset),
            "magnitude": float(point.magnitude),
        }
        if "duration" in fault:
            f["end"] = float(point.onset) + float(fault["duration"])
        for k in ("frequency", "duty"):
            if k in fault:
                f[k] = float(fault[k])
        base["faults"] = [f]
    else:
        base["faults"] = [{"type": "none"}]
        if math.isfinite(float(point.onset)):
            base["split_at"] = float(point.onset)
    base.pop("name", None)
    return Scenario.from_dict(base, name="sweep-point")
