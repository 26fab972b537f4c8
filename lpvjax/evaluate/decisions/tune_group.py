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

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...choices import Detector
from ...progress import reporting
from . import thresholds as th
from .points import Point, detectors_runner, fault_free, simulate_point
from .tune import (
    TuneRequest,
    checked_request,
    flights_reporting,
    record_startup,
    record_validation,
    tune,
    tuned_payload,
    tuning_point,
)

__all__ = ["tune_detectors"]


def tune_detectors(
    design: Any,
    request: TuneRequest,
    detectors: Sequence[str] = (Detector.INNOVATION, Detector.CUSUM),
    *,
    runner: Callable | None = None,
) -> list[dict]:
    """:func:`~lpvjax.evaluate.decisions.tune.tune` of every detector of ``detectors``, one pass per flight set.

    Parameters are those of :func:`~lpvjax.evaluate.decisions.tune.tune` (``request.detector`` aside: each of
    ``detectors`` in turn; ``request.det_calibration``: every baseline's), and it reports as it does (one bar
    over the flights of every detector); a runner without a one-pass counterpart (:func:`~lpvjax.evaluate.decisions.points.detectors_runner`) tunes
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
    multi = detectors_runner(runner or simulate_point)
    if multi is None or len(detectors) < 2:
        return [tune(design, dataclasses.replace(request, detector=d), runner=runner) for d in detectors]
    req = checked_request(design, request)
    n, seed, vn, vseed, scenario = req.n, req.seed, req.validate_n, req.validate_seed, req.scenario
    det_calibration = req.det_calibration
    p = design.p
    points = [fault_free(Point(persistence=req.persistence, detector=d)) for d in detectors]
    tune_points = [tuning_point(pt, scenario) for pt in points]
    prog, flights = flights_reporting(n + vn)
    say = flights.say
    t0 = time.perf_counter()
    say(f"tune: {n} fault-free flights, seed {seed} ({', '.join(detectors)} on the same flights)")
    with reporting(flights):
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
        tr = th.tune_thresholds(res, req.far, req.correction, req.min_exceed, req.confidence)
        payload = tuned_payload(res, tr, design, tp, req, d, det_calibration if d != Detector.GOS else None)
        payload["scenario_name"] = str(req.scenario_name)
        record_startup(payload, res)
        trs.append(tr)
        payloads.append(payload)
    if vn:
        say(f"validate: {vn} fresh fault-free flights, seed {vseed}")
        with reporting(flights):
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
            record_validation(payload, res, vres, tr, req, d, p)
    wall = time.perf_counter() - t0
    for payload in payloads:
        payload["wall_seconds"] = wall
    prog.close()
    return payloads
