"""Thresholds of several detectors tuned and validated on ONE set of flights each (:func:`tune_detectors`).

:func:`lpvjax.evaluate.decisions.tune.tune` flies ``n`` fault-free tuning flights and ``validate_n`` held-out ones
for one detector.  The baselines of one loop (``innovation``, ``cusum``) are tuned on the same seeds with the
same calibration, so their flights are the same: :func:`tune_detectors` flies each set once for all of them
(:func:`lpvjax.evaluate.decisions.points.simulate_points`, each detector's result bit-identical to its own run)
and returns, per detector, the payload :func:`~lpvjax.evaluate.decisions.tune.tune` returns for it (the same
content, its timing aside).  The GOS is tuned first (:func:`~lpvjax.evaluate.decisions.tune.tune`): its tuning
flights calibrate the baselines.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...progress import Progress, reporting
from . import thresholds as th
from .points import Point, detectors_runner, fault_free, simulate_point
from .tune import (
    _checked_inputs,
    _n_residuals,
    _record_startup,
    _split_point,
    _tuned_payload,
    record_validation,
    tune,
    tuning_scenario,
)

__all__ = ["tune_detectors"]


def tune_detectors(
    design: Any,
    n: int,
    seed: int,
    far: float,
    persistence: int = 1,
    correction: str = "joint",
    validate_n: int | None = None,
    validate_seed: int | None = None,
    scenario: dict | None = None,
    level: float = 0.95,
    min_exceed: int = 5,
    confidence: float | None = None,
    runner: Callable | None = None,
    log: Callable[[str], None] | None = None,
    progress: bool | Progress = False,
    detectors: Sequence[str] = ("innovation", "cusum"),
    det_calibration: dict | None = None,
    scenario_name: str = "fault-free",
) -> list[dict]:
    """:func:`~lpvjax.evaluate.decisions.tune.tune` of every detector of ``detectors``, one pass per flight set.

    Parameters are those of :func:`~lpvjax.evaluate.decisions.tune.tune` (``det_calibration``: every baseline's);
    a runner without a one-pass counterpart (:func:`~lpvjax.evaluate.decisions.points.detectors_runner`) tunes
    the detectors one by one.

    Returns
    -------
    list of dict
        The payloads, in the order of ``detectors``.

    Raises
    ------
    ConfigError
        As :func:`~lpvjax.evaluate.decisions.tune.tune`, before simulating.
    """
    kw = dict(
        persistence=persistence,
        correction=correction,
        validate_n=validate_n,
        validate_seed=validate_seed,
        scenario=scenario,
        level=level,
        min_exceed=min_exceed,
        confidence=confidence,
        runner=runner,
        log=log,
        progress=progress,
        det_calibration=det_calibration,
        scenario_name=scenario_name,
    )
    multi = detectors_runner(runner or simulate_point)
    if multi is None or len(detectors) < 2:
        return [tune(design, n, seed, far, detector=d, **kw) for d in detectors]
    far, n, persistence, confidence, vn, vseed = _checked_inputs(
        design,
        n,
        seed,
        far,
        persistence,
        correction,
        validate_n,
        validate_seed,
        level,
        min_exceed,
        confidence,
    )
    p = _n_residuals(design)
    points = [fault_free(Point(persistence=persistence, detector=d)) for d in detectors]
    scenario = tuning_scenario(scenario)
    tune_points = [_split_point(pt, scenario) for pt in points]
    prog = progress if isinstance(progress, Progress) else Progress(n + vn, "flights", enabled=bool(progress))
    say = prog.wrap(log or (lambda s: None))
    t0 = time.perf_counter()
    say(f"tune: {n} fault-free flights, seed {seed} ({', '.join(detectors)} on the same flights)")
    with reporting(progress=prog, log=say if log else None):
        results = multi(
            design,
            tune_points,
            n,
            seed,
            [np.ones((p, 1))] * len(points),
            scenario or {},
            calibration=det_calibration,
        )
    trs, payloads = [], []
    for d, res, tp in zip(detectors, results, tune_points):
        tr = th.tune_thresholds(res, far, correction, min_exceed, confidence)
        payload = _tuned_payload(
            res,
            tr,
            design,
            tp,
            n,
            seed,
            far,
            persistence,
            correction,
            confidence,
            scenario,
            d,
            det_calibration if d != "gos" else None,
        )
        payload["scenario_name"] = str(scenario_name)
        _record_startup(payload, res)
        trs.append(tr)
        payloads.append(payload)
    if vn:
        say(f"validate: {vn} fresh fault-free flights, seed {vseed}")
        with reporting(progress=prog, log=say if log else None):
            vresults = multi(
                design,
                points,
                vn,
                vseed,
                [tr.thresholds[:, None] for tr in trs],
                scenario or {},
                calibration=det_calibration,
            )
        for d, res, vres, tr, payload in zip(detectors, results, vresults, trs, payloads):
            record_validation(
                payload, res, vres, tr, vseed, far, level, d, p, correction, min_exceed, confidence
            )
    wall = time.perf_counter() - t0
    for payload in payloads:
        payload["wall_seconds"] = wall
    if not isinstance(progress, Progress):
        prog.close()
    return payloads
