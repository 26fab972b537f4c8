"""One Monte Carlo grid point: what to simulate, and the single call into the simulator.

Everything that evaluates designs (``tune``, ``sweep``, ``compare``,
``paper``) goes through :func:`simulate_point`, so the simulator's
interface (``lpvjax.simulate.simulate``, ``docs/interfaces.md`` §2) is
used in one place only.  Tests inject a fake runner with the same
signature (see :data:`Runner`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any, Callable, Protocol

import numpy as np


__all__ = ["Point", "Runner", "simulate_point", "threshold_grid", "DEFAULT_SCALES", "fault_free", "fault_free_twin",
           "point_scenario"]

#: Multipliers of the operating thresholds recorded as extra threshold columns
#: (column 0 is always the operating point, scale 1); ROC curves use them.
DEFAULT_SCALES: tuple[float, ...] = (1.0, 0.5, 0.7, 0.85, 1.2, 1.5, 2.0, 3.0)


@dataclasses.dataclass(frozen=True)
class Point:
    """One cell of a sweep grid (fault-free when ``fault_sensor < 0``)."""

    design: str = "default"
    fault_type: str = "bias"
    fault_sensor: int = 0
    magnitude: float = 0.0
    onset: float = 20.0
    persistence: int = 1
    disturbance: float | None = None
    threshold_scale: float = 1.0

    def key(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if d["disturbance"] is None:
            d["disturbance"] = math.nan
        return d


def fault_free(p: Point) -> Point:
    """A fault-free point with no onset: the whole evaluated flight is "pre" (threshold tuning)."""
    return dataclasses.replace(p, fault_type="none", fault_sensor=-1, magnitude=0.0, onset=math.inf)


def fault_free_twin(p: Point) -> Point:
    """The fault-free counterpart of a sweep point (same design, persistence, disturbance, thresholds)
    that keeps the point's onset ``t_on``: its flights are split into pre = ``[eval_start, t_on)`` and
    post = ``[t_on, T]``, so its post-onset peaks are the ROC negatives over the positives' window."""
    return dataclasses.replace(p, fault_type="none", fault_sensor=-1, magnitude=0.0)


#: Sensor slot carrying the zero-magnitude bias that splits a fault-free twin's window at its onset.
_SPLIT_SENSOR = 0


class Runner(Protocol):
    def __call__(self, design: Any, point: Point, n: int, seed: int, thresholds: np.ndarray,
                 scenario: dict) -> Any: ...


def threshold_grid(thresholds, scales=DEFAULT_SCALES, threshold_scale: float = 1.0) -> np.ndarray:
    """(p, J) threshold matrix: the operating vector times each scale (column 0: scale 1)."""
    thr = np.asarray(thresholds, float) * float(threshold_scale)
    sc = [1.0] + [float(s) for s in scales if float(s) != 1.0]
    return thr[:, None] * np.asarray(sc)[None, :]


def simulate_point(design: Any, point: Point, n: int, seed: int, thresholds: np.ndarray,
                   scenario: dict | None = None) -> Any:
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

    Returns
    -------
    SimResult
    """
    from . import simulate as sim  # lazy: JAX is imported only when simulating

    scen = point_scenario(point, scenario)
    res = sim.simulate(design, scen, n=n, seed=seed, thresholds=thresholds, persistence=int(point.persistence))
    if _is_split_twin(point):
        _relabel_fault_free(res.table)
    return res


def _is_split_twin(point: Point) -> bool:
    return point.fault_sensor < 0 and math.isfinite(float(point.onset))


def _relabel_fault_free(table) -> None:
    """Label a split fault-free twin's rows as fault-free (``fault_sensor = -1``) keeping their onset.

    The simulator's ``"none"`` slot cannot carry a finite onset (its onset is forced to ``inf``), so
    the twin runs a *zero-magnitude bias*: ``y = y_clean + 0`` is bit-for-bit the fault-free
    measurement, but the slot's onset splits the windows (``r{k}_ppeak_pre/post``,
    ``first_alarm_pre/post``) at ``t_on``.
    """
    table["fault_sensor"] = -1
    table["fault_type"] = "none"
    table["magnitude"] = 0.0
    table["end"] = math.inf
    if "frequency" in table.columns:
        table["frequency"] = 0.0
    if "n_faults" in table.columns:
        table["n_faults"] = 0


def point_scenario(point: Point, scenario: dict | None = None) -> Any:
    """The :class:`lpvjax.scenarios.Scenario` that :func:`simulate_point` runs for ``point``
    (built-in ``fault-free`` base, overridden by ``scenario``, plus the point's fault and disturbance)."""
    from .scenarios import BUILTIN, Scenario

    base = copy.deepcopy(BUILTIN["fault-free"])
    sc = copy.deepcopy(dict(scenario or {}))
    fault = sc.pop("fault", {}) or {}
    for k, v in sc.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            base[k] = base[k] | v
        else:
            base[k] = v
    if point.disturbance is not None and not (isinstance(point.disturbance, float) and math.isnan(point.disturbance)):
        base["disturbance"] = dict(base.get("disturbance", {})) | {"amplitude": float(point.disturbance)}
    if point.fault_sensor >= 0:
        f = {"type": point.fault_type, "sensor": int(point.fault_sensor), "onset": float(point.onset),
             "magnitude": float(point.magnitude)}
        if "duration" in fault:
            f["end"] = float(point.onset) + float(fault["duration"])
        for k in ("frequency", "duty"):
            if k in fault:
                f[k] = float(fault[k])
        base["faults"] = [f]
    elif _is_split_twin(point):
        # zero-magnitude bias: fault-free measurements, windows split at the onset (see _relabel_fault_free)
        base["faults"] = [{"type": "bias", "sensor": _SPLIT_SENSOR, "onset": float(point.onset), "magnitude": 0.0}]
    else:
        base["faults"] = []
    base.pop("name", None)
    return Scenario.from_dict(base, name="sweep-point")


RunnerFn = Callable[..., Any]
