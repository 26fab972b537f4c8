"""The start-up check of a run: do the fault-free residual peaks cluster at the start of the evaluation window?

A start-up transient (the paper's x_hat(0), paper-notes §21) that leaks into the evaluation window puts the
fault-free flights' pre-window peaks at its start; the counts are additive over chunks, so a run written chunk by
chunk (:mod:`lpvjax.sim.stream`) checks the same flights as one held in memory.
"""

from __future__ import annotations

import numpy as np

from ..choices import Detector
from .results import SimResult
from .scenarios import Scenario

__all__ = [
    "STARTUP_BAND",
    "STARTUP_SHARE",
    "stat_name",
    "startup_counts",
    "startup_message",
    "startup_transient",
]


#: Share of the pre window called its "start" by the start-up check, and the share of flights whose peak may fall
#: there before it warns (a stationary residual puts ~5 % of its peaks there).
STARTUP_BAND, STARTUP_SHARE = 0.05, 0.25


def startup_counts(res: SimResult, scenario: Scenario) -> tuple[int, np.ndarray]:
    """``(fault-free valid flights, per residual how many of them peak in the start band)`` of
    :func:`startup_transient` (additive over chunks)."""
    tab = res.table
    sel = (tab["status"].to_numpy() == "ok") & (tab["fault_sensor"].to_numpy() < 0)
    end = np.minimum(tab["split"].to_numpy(float)[sel], scenario.horizon)
    band = scenario.eval_start + STARTUP_BAND * (end - scenario.eval_start)
    tp = np.asarray(res.peaks.tpeak_pre, float)[sel]
    return int(sel.sum()), np.sum(tp <= band[:, None], axis=0)


def stat_name(k: int, sensors: list[str] | None, detector: str = Detector.GOS) -> str:
    """Statistic ``k`` named as the report names it: r¬s for a GOS residual (or its CUSUM), the sensor's own
    normalized innovation for the innovation test; ``r<k>`` without sensor names."""
    if sensors is None or not 0 <= k < len(sensors):
        return f"r{k}"
    return f"the innovation of {sensors[k]}" if detector == Detector.INNOVATION else f"r¬{sensors[k]}"


def startup_message(
    n_sel: int,
    hits: np.ndarray,
    scenario: Scenario,
    sensors: list[str] | None = None,
    detector: str | None = None,
) -> str:
    """The start-up warning from :func:`startup_counts` (``""`` when there is nothing to say).

    The statistic is named as the report names it (:func:`stat_name`) when ``sensors`` is given; the advice says what the run can still change (the estimate start only when it is not already
    started from the measurements).
    """
    if n_sel < 20:
        return ""
    share = np.asarray(hits, float) / n_sel
    worst = int(np.argmax(share))
    if share[worst] <= STARTUP_SHARE:
        return ""
    name = stat_name(worst, sensors, detector or Detector.GOS)
    if getattr(scenario, "estimate_init", "measured") == "measured":
        fix = (
            "the estimate already starts from the measurements, so the transient is the loop's own (a "
            "mismatched plant, gusts, set points): start the evaluation later (eval_start)"
        )
    else:
        fix = "start the estimate from the measurements (estimate_init = 'measured') or start the evaluation later"
    return (
        f"fault-free residual peaks cluster at the start of the evaluation window: {100 * share[worst]:.0f} % "
        f"of {name}'s peaks fall in the first {100 * STARTUP_BAND:g} % of [eval_start = "
        f"{scenario.eval_start:g} s, split or T] (a stationary residual puts ~{100 * STARTUP_BAND:g} % there); a "
        f"start-up transient leaks into the statistics: {fix}"
    )


def startup_transient(
    res: SimResult, scenario: Scenario, sensors: list[str] | None = None, detector: str | None = None
) -> str:
    """A warning when the fault-free flights' pre-window residual peaks cluster at the start of the evaluation
    window (a start-up transient leaking into the statistics, paper-notes §21); ``""`` when they do not."""
    return startup_message(*startup_counts(res, scenario), scenario, sensors, detector)
