"""The GOS against the baseline detectors on the same flights: paired detection, false-alarm and delay tests.

A sweep with ``[grid] detector = ["gos", "innovation", "cusum"]`` flies every cell's realizations once per
detector with the same seed: the flights (disturbance, faults, plant) are the same, only the statistic the
alarms are raised on differs (:mod:`lpvjax.sim.blocks.detector`), each tuned to the same false-alarm target.  So the
comparison is paired (common random numbers):

* detection rate: McNemar on the flights evaluable under both (valid and not pre-alarmed in both);
* false-alarm rate: McNemar on the fault-free twins' flights;
* detection delay: the median of the paired differences (baseline minus GOS) over the flights both
  detected, with a bootstrap interval, and the Wilcoxon signed-rank p-value (two-sided; zero differences
  dropped, p = 1 when every pair ties);
* isolation: McNemar on correct isolation over the same evaluable flights.

How a baseline decides (:func:`baseline_decisions`): detection is any of its statistics alarming in the
detection interval (an all-ones incidence); isolation is the textbook reading of its alarms, rule
``"earliest"`` with its own incidence: for ``innovation`` the identity (the sensor whose own normalized
innovation alarms first — the measurement an EKF's innovation gate rejects), for ``cusum`` the GOS incidence
(its statistics are CUSUMs of the GOS residuals), without the GOS's isolation window: a CUSUM integrates, so
its statistics cross their thresholds seconds apart, and the decision is taken when the alarms so far match one
incidence column, however long after the first one that is (within the detection interval).  The CFARs
(``cfar``, ``cfar_robust``: the GOS norms rescaled by their own recent noise) are read as the GOS members: the GOS
incidence for detection and isolation, with the isolation window.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as st

from ...choices import Detector, IsolationReading, Rule, detector_info
from ...sim.faults import target_name
from .. import stats
from .isolation import decide
from .pairs import pair_flights
from .points import CELL_KEYS

__all__ = [
    "detectors_of",
    "baseline_table",
    "false_alarm_pairs",
    "wilcoxon_p",
    "baseline_decisions",
    "isolation_incidence",
    "detection_incidence",
]


def detection_incidence(detector: str, incidence) -> np.ndarray:
    """The incidence a detector's detections are counted with: the GOS's own (also for a statistic read with it,
    :attr:`~lpvjax.choices.IsolationReading.INCIDENCE`), all ones for a baseline (any of its statistics counts)."""
    inc = np.asarray(incidence)
    own = detector == Detector.GOS or detector_info(detector).isolation == IsolationReading.INCIDENCE
    return inc if own else np.ones_like(inc)


def isolation_incidence(detector: str, incidence) -> np.ndarray:
    """The incidence a baseline isolates with (its :class:`~lpvjax.choices.IsolationReading`): identity (its own
    sensor's statistic) or the GOS's (the signature)."""
    inc = np.asarray(incidence)
    own = detector_info(detector).isolation == IsolationReading.OWN_SENSOR
    return np.eye(inc.shape[0], dtype=inc.dtype) if own else inc


def baseline_decisions(
    res, detector: str, incidence, window: float, after_end: float = 0.0, threshold_column: int = 0
) -> pd.DataFrame:
    """A baseline detector's decisions (module docstring): detection on any statistic, isolation by the rule
    ``"earliest"`` with :func:`isolation_incidence` (a flight detected but not isolated is ``unknown``/none)."""
    inc = np.asarray(incidence)
    no_window = detector_info(detector).isolation == IsolationReading.SIGNATURE
    dec = decide(
        res,
        threshold_column,
        incidence=detection_incidence(detector, inc),
        window=window,
        after_end=after_end,
        rule=Rule.EARLIEST,
    )
    iso = decide(
        res,
        threshold_column,
        incidence=isolation_incidence(detector, inc),
        window=1e9 if no_window else window,
        after_end=after_end,
        rule=Rule.EARLIEST,
    )  # 1e9 s: no window
    dec["isolated"] = np.where(
        dec["detected"].to_numpy(bool), iso["isolated"].to_numpy(), dec["isolated"].to_numpy()
    )
    dec["signature"] = iso["signature"]
    return dec


#: A cell without its detector: the pairs of a GOS flight and a baseline flight are grouped by it.
_CELL = [k for k in CELL_KEYS if k != "detector"]


def detectors_of(decided: pd.DataFrame) -> list[str]:
    """The detectors of a sweep's decided table, GOS first."""
    if "detector" not in decided:
        return [Detector.GOS]
    found = list(pd.unique(decided["detector"]))
    return sorted(found, key=lambda d: (d != Detector.GOS, d))


def _paired(decided: pd.DataFrame, base: str, other: str) -> pd.DataFrame:
    return pair_flights(
        decided,
        "detector",
        base,
        other,
        ["status", "pre_alarmed", "detected", "detection_delay", "false_alarm", "isolated"],
    )


def baseline_table(
    decided: pd.DataFrame, sensors: Sequence[str], level: float = 0.95, seed: int = 0
) -> pd.DataFrame:
    """One row per faulty cell and baseline: paired detection and delay against the GOS.

    Columns: ``detector``, ``sensor``, ``fault_type``, ``magnitude`` (and the other cell keys that vary),
    ``n`` (flights evaluable under both), ``det_gos``, ``det_base`` (rates over them), ``gos_only``,
    ``base_only`` (discordant flights), ``p_det`` (McNemar), ``delay_gos``, ``delay_base`` (medians over the
    flights both detected, s), ``d_delay`` [``d_lo``, ``d_hi``] (median paired difference baseline - GOS
    and its bootstrap interval), ``p_delay`` (sign-flip).
    """
    dets = detectors_of(decided)
    rows = []
    faulty = decided[decided["fault_sensor"] >= 0]
    for other in dets[1:]:
        pr = _paired(faulty, Detector.GOS, other)
        if pr.empty:
            continue
        for key, g in pr.groupby(_CELL, dropna=False, sort=True):
            cell: dict[str, Any] = dict(zip(_CELL, key))  # the cell's keys: sensor code, type, magnitude, ...
            ev = (
                (g["status_a"].to_numpy() == "ok")
                & (g["status_b"].to_numpy() == "ok")
                & ~g["pre_alarmed_a"].to_numpy(bool)
                & ~g["pre_alarmed_b"].to_numpy(bool)
            )
            da, db = g["detected_a"].to_numpy(bool)[ev], g["detected_b"].to_numpy(bool)[ev]
            n = int(ev.sum())
            mc = stats.mcnemar(da, db) if n else None
            both = da & db
            ta = g["detection_delay_a"].to_numpy(float)[ev][both]
            tb = g["detection_delay_b"].to_numpy(float)[ev][both]
            dd = tb - ta
            dd = dd[np.isfinite(dd)]
            if dd.size >= 2:
                if np.ptp(dd) <= 1e-9 * max(1.0, float(np.max(np.abs(dd)))):  # one value: nothing to resample
                    est = lo = hi = float(np.median(dd))
                else:
                    est, lo, hi = stats.bootstrap_ci(dd, "median", level, seed=seed)
                p_delay = wilcoxon_p(dd)
            else:
                est = lo = hi = p_delay = math.nan
            truth = int(cell["fault_sensor"])
            ia = da & (g["isolated_a"].to_numpy()[ev] == truth)
            ib = db & (g["isolated_b"].to_numpy()[ev] == truth)
            mi = stats.mcnemar(ia, ib) if n else None
            rows.append(
                {
                    "detector": other,
                    "sensor": target_name(int(cell["fault_sensor"]), sensors),
                    **cell,
                    "n": n,
                    "iso_gos": ia.mean() if n else math.nan,
                    "iso_base": ib.mean() if n else math.nan,
                    "p_iso": mi.pvalue if mi else math.nan,
                    "det_gos": da.mean() if n else math.nan,
                    "det_base": db.mean() if n else math.nan,
                    "gos_only": mc.b if mc else 0,
                    "base_only": mc.c if mc else 0,
                    "p_det": mc.pvalue if mc else math.nan,
                    "delay_gos": float(np.median(ta)) if ta.size else math.nan,
                    "delay_base": float(np.median(tb)) if tb.size else math.nan,
                    "d_delay": est,
                    "d_lo": lo,
                    "d_hi": hi,
                    "p_delay": p_delay,
                }
            )
    return pd.DataFrame(rows)


def wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (zeros dropped; 1 when all tie)."""
    d = np.asarray(d, float)
    d = d[np.abs(d) > 1e-12]
    if d.size == 0:
        return 1.0
    res = st.wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    # a WilcoxonResult; scipy's nan-policy decorator hides its type from the checker
    return float(res.pvalue)  # pyright: ignore[reportAttributeAccessIssue]


def false_alarm_pairs(decided: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """Per baseline and fault-free twin cell: the paired false-alarm rates of GOS and baseline (McNemar).

    Twins at different onsets are the same flights (common seeds); one row per (design, persistence,
    disturbance, variant, threshold scale) with the earliest onset's twin.
    """
    dets = detectors_of(decided)
    free = decided[decided["fault_sensor"] < 0]
    rows = []
    for other in dets[1:]:
        pr = _paired(free, Detector.GOS, other)
        if pr.empty:
            continue
        keys = ["design", "persistence", "disturbance", "threshold_scale", "variant"]
        for key, g in pr.groupby(keys, dropna=False, sort=True):
            g = g[g["onset"] == g["onset"].min()]
            ok = (g["status_a"].to_numpy() == "ok") & (g["status_b"].to_numpy() == "ok")
            fa, fb = g["false_alarm_a"].to_numpy(bool)[ok], g["false_alarm_b"].to_numpy(bool)[ok]
            n = int(ok.sum())
            mc = stats.mcnemar(fa, fb)
            _, la, ha = stats.proportion_interval(int(fa.sum()), n, level)
            _, lb, hb = stats.proportion_interval(int(fb.sum()), n, level)
            rows.append(
                {
                    "detector": other,
                    **dict(zip(keys, key)),
                    "n": n,
                    "fa_gos": int(fa.sum()),
                    "far_gos": fa.mean() if n else math.nan,
                    "far_gos_lo": float(la),
                    "far_gos_hi": float(ha),
                    "fa_base": int(fb.sum()),
                    "far_base": fb.mean() if n else math.nan,
                    "far_base_lo": float(lb),
                    "far_base_hi": float(hb),
                    "p_far": mc.pvalue,
                }
            )
    return pd.DataFrame(rows)
