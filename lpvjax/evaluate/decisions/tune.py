"""Threshold tuning to a per-flight false-alarm target, with held-out validation.

Procedure (``lpvjax tune``):

1. Check that ``n`` fault-free runs suffice for the target
   (:func:`lpvjax.evaluate.decisions.thresholds.required_runs`); otherwise fail before
   simulating, saying how many are needed.
2. Simulate ``n`` fault-free flights with seed ``seed`` and set each
   residual's threshold from the empirical quantile of its persistent
   pre-onset peak ``r{k}_ppeak_pre`` (:func:`lpvjax.evaluate.decisions.thresholds.tune_thresholds`),
   with a correction for the number of residuals.
   By default the realized FAR is on target on average; with
   ``confidence`` (e.g. 0.95) the thresholds are upper tolerance bounds so
   that the realized FAR is at most the target with that confidence.
3. Validate on ``validate_n`` fresh fault-free flights (seed
   ``validate_seed``, default ``seed + 1``; different seeds give independent
   streams): the verdict is ``"pass"`` when the one-sided upper confidence
   bound of the held-out FAR is at most the target, ``"fail"`` when the
   lower bound is above it, ``"undersized"`` when ``validate_n`` is too
   small for any pass, else ``"inconclusive"``
   (:func:`lpvjax.evaluate.decisions.thresholds.validate_far`).  The thresholds are
   returned whatever the verdict; the verdict travels inside the file.

The thresholds file (JSON) holds ``thresholds`` (one per residual),
``persistence``, ``far_target``, ``correction``, ``confidence`` and
``far_guarantee`` (the promise in words), ``n``, ``seed``,
``design_hash``, ``eval_start``, ``scenario`` (the flight conditions tuned on, overrides of the
fault-free base) and ``scenario_name``, the ``validation`` block (with
``verdict``) and ``calibration`` (held-out FAR at several targets, :func:`calibration`).  A hand-written file
needs only ``thresholds`` (and ``persistence``, default 1); a ``validation`` block without ``verdict`` is
refused: an older lpvjax made it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import check_int
from ...choices import Correction, Detector
from ...errors import ConfigError
from ...io import atomic_write_json, read_config_text, versions
from ...progress import Progress, Reporter, ambient, reporting
from ...sim.blocks.detector import TEXTBOOK_GATE, calibrate
from ..stats import one_sided_bounds
from . import thresholds as th
from .points import SWEEP_DTYPE, Point, fault_free, point_scenario, simulate_point

__all__ = [
    "TuneRequest",
    "Thresholds",
    "tune",
    "load_thresholds",
    "write_thresholds",
    "tuning_scenario",
    "detector_calibration",
    "check_fixed_thresholds",
    "CheckedRequest",
    "checked_request",
    "tuning_point",
    "tuned_payload",
    "record_startup",
    "record_validation",
    "calibration",
    "flights_reporting",
]


def detector_calibration(payload: dict | None, what: str) -> dict:
    """The baseline detectors' calibration (``r_mean``, ``r_std``, ``innov_rms``) that a GOS thresholds payload
    records (:func:`tune`); ``what`` names the payload in the one-line error when it has none."""
    cal = (payload or {}).get("detector_calibration")
    if (payload or {}).get("detector", Detector.GOS) != Detector.GOS or not cal:
        raise ConfigError(
            f"{what} is not GOS thresholds with a detector calibration (detector_calibration, recorded "
            "by 'lpvjax tune'): re-tune the GOS"
        )
    return {k: cal[k] for k in ("r_mean", "r_std", "innov_rms")}


def tuning_scenario(scenario: dict | None) -> dict:
    """The scenario thresholds are tuned on: without the on-line supervisor (``reconfigure``).

    Up to its first alarm a flight with the supervisor is bit-identical to one without
    (:mod:`lpvjax.sim.blocks.supervisor`), so whether a fault-free flight alarms at the operating thresholds, or at
    any lower ones, is the same with and without it; the supervisor needs the thresholds, so they are
    tuned and validated on the loop without it.
    """
    return {k: v for k, v in (scenario or {}).items() if k != "reconfigure"}


@dataclasses.dataclass(frozen=True)
class TuneRequest:
    """What a threshold tuning computes (``lpvjax tune``'s options, or a sweep's ``[thresholds]`` for one loop).

    Attributes
    ----------
    n, seed : int
        Fault-free tuning runs and their seed.
    far : float
        Per-flight false-alarm target in (0, 1).
    persistence : int
        Consecutive samples above threshold that raise an alarm.
    correction : Correction
        Correction for the number of residuals (see
        :func:`lpvjax.evaluate.decisions.thresholds.tune_thresholds`).
    validate_n, validate_seed : int, optional
        Held-out runs (default ``n``) and seed (default ``seed + 1``);
        ``validate_n = 0`` skips validation.
    scenario : dict, optional
        Base scenario options passed to the simulator.
    level : float
        Confidence level of the validation bounds (one-sided for the
        verdict).
    min_exceed : int
        See :func:`lpvjax.evaluate.decisions.thresholds.tune_thresholds`.
    confidence : float, optional
        ``None``: FAR on target on average; e.g. 0.95: FAR <= target with
        that confidence (see :func:`lpvjax.evaluate.decisions.thresholds.tune_thresholds`).
    detector : Detector
        The detection statistic (:class:`lpvjax.choices.Detector`); a baseline needs ``det_calibration``.
    det_calibration : dict, optional
        A baseline's calibration (``payload["detector_calibration"]`` of the GOS thresholds tuned on the same
        loop).  The GOS payload records one from its own tuning flights.
    scenario_name : str
        The name of the scenario whose flight conditions ``scenario`` holds (recorded as ``scenario_name``,
        so that a run at these thresholds can say when it flies another one).
    """

    n: int
    seed: int
    far: float
    persistence: int = 1
    correction: str = Correction.JOINT
    validate_n: int | None = None
    validate_seed: int | None = None
    scenario: dict | None = None
    level: float = 0.95
    min_exceed: int = 5
    confidence: float | None = None
    detector: str = Detector.GOS
    det_calibration: dict | None = None
    scenario_name: str = "fault-free"


def tune(
    design: Any,
    request: TuneRequest,
    *,
    runner: Callable | None = None,
    dtype: str | None = None,
) -> dict:
    """Tune and validate thresholds; return the thresholds-file payload.

    Reports to the enclosing :func:`lpvjax.progress.reporting` block (silent outside one): a line per stage
    and one progress bar over the tuning and validation flights (rate and ETA without compile time), which
    the simulations advance (:func:`flights_reporting`).

    Parameters
    ----------
    design : Design
    request : TuneRequest
        What to tune (flights, target, correction, validation, scenario, detector).
    runner : callable, optional
        Replaces :func:`lpvjax.evaluate.decisions.points.simulate_point` (tests).
    dtype : str, optional
        Precision of the flights (default: the sweeps', :data:`~lpvjax.evaluate.decisions.points.SWEEP_DTYPE`).

    Returns
    -------
    dict
        The payload (``thresholds`` as a list), with ``validation`` (its
        ``verdict`` says whether the held-out run confirms the target).

    Raises
    ------
    ConfigError
        Bad target, confidence, level or correction, too few runs (all
        before simulating).
    """
    run = runner or simulate_point
    if dtype is not None and dtype != SWEEP_DTYPE:  # the runner's own default otherwise (fakes take none)
        run = functools.partial(run, dtype=dtype)
    req = checked_request(design, request)
    n, seed, vn, vseed, scenario, detector = (
        req.n,
        req.seed,
        req.validate_n,
        req.validate_seed,
        req.scenario,
        req.detector,
    )
    p = design.p
    point = fault_free(Point(persistence=req.persistence, detector=detector))
    extra: dict[str, Any] = {"calibration": req.det_calibration} if detector != Detector.GOS else {}
    tune_point = tuning_point(point, scenario)
    placeholder = np.ones((p, 1))  # the persistent peaks do not depend on the recorded thresholds
    prog, flights = flights_reporting(n + vn)
    say = flights.say
    t0 = time.perf_counter()
    say(f"tune: {n} fault-free flights, seed {seed}")
    with reporting(flights):
        res = run(design, tune_point, n, seed, placeholder, scenario or {}, **extra)
    tr = th.tune_thresholds(res, req.far, req.correction, req.min_exceed, req.confidence)
    payload = tuned_payload(res, tr, design, tune_point, req, detector, req.det_calibration)
    payload["scenario_name"] = str(req.scenario_name)
    record_startup(payload, res)
    if vn:
        say(f"validate: {vn} fresh fault-free flights, seed {vseed}")
        with reporting(flights):
            vres = run(design, point, vn, vseed, tr.thresholds[:, None], scenario or {}, **extra)
        record_validation(payload, res, vres, tr, req, detector, p)
    payload["wall_seconds"] = time.perf_counter() - t0
    prog.close()
    return payload


def flights_reporting(total: int) -> tuple[Progress, Reporter]:
    """``(bar, reporter)`` of a tuning over ``total`` flights, from :func:`lpvjax.progress.ambient`: one bar over
    them, and the reporter that its lines and its simulations report to (through any runner): the lines to the
    ambient log (bar-safe), the simulations advancing the bar, their "compiling ..." lines to that log, else
    to the bar's stream."""
    rep = ambient()
    prog = rep.open(total, "flights")
    return prog, rep.replace(log=prog.wrap(rep.log) if rep.log else None, bar=prog)


def record_startup(payload: dict, res: Any) -> None:
    """Keep the simulator's start-up warning of the tuning (or validation) flights in the payload, so that
    the report that uses these thresholds can say it (the first one, when both runs warn)."""
    msg = (getattr(res, "meta", None) or {}).get("startup_warning")
    if msg and "startup_warning" not in payload:
        payload["startup_warning"] = str(msg)


class CheckedRequest(TuneRequest):
    """A :class:`TuneRequest` checked and resolved (:func:`checked_request`)."""

    validate_n: int
    validate_seed: int
    scenario: dict


def checked_request(design: Any, req: TuneRequest) -> CheckedRequest:
    """The request checked before anything is simulated: target, counts, confidence and level checked, the
    validation flights and their seed resolved, the scenario the one tuned on (:func:`tuning_scenario`)."""
    far = th.check_far(req.far)
    n = check_int(req.n, "n")
    persistence = check_int(req.persistence, "persistence")
    confidence = th.check_confidence(req.confidence)
    th.check_enough_runs(n, far, design.p, req.correction, req.min_exceed, confidence)
    vn = n if req.validate_n is None else check_int(req.validate_n, "validate_n", 0)
    vseed = req.seed + 1 if req.validate_seed is None else int(req.validate_seed)
    if vn and vseed == req.seed:
        raise ConfigError("validate_seed: must differ from seed (validation needs fresh realizations)")
    if vn:
        one_sided_bounds(0, 1, req.level)  # a bad validation level fails before simulating
    fields = {f.name: getattr(req, f.name) for f in dataclasses.fields(TuneRequest)}
    fields |= {
        "far": far,
        "n": n,
        "persistence": persistence,
        "confidence": confidence,
        "validate_n": vn,
        "validate_seed": vseed,
        "scenario": tuning_scenario(req.scenario),
    }
    return CheckedRequest(**fields)


def tuning_point(point: Point, scenario: dict | None) -> Point:
    """The tuning flights' point: split mid-flight, on a sample.

    The thresholds use the whole flight (the larger of the two windows' peaks), and the early window after
    the split records the fault-free onset statistic of the directional rule (lpvjax.evaluate.decisions.rules).
    """
    base = point_scenario(point, scenario or {})
    t_split = base.eval_start + 0.5 * (base.horizon - base.eval_start)
    return dataclasses.replace(point, onset=round(t_split / base.dt) * base.dt)


def tuned_payload(
    res: Any,
    tr: Any,
    design: Any,
    tune_point: Point,
    req: CheckedRequest,
    detector: str,
    det_calibration: dict | None,
) -> dict[str, Any]:
    """The thresholds-file payload of the tuning flights ``res`` and their thresholds ``tr`` (no validation)."""
    n, seed, scenario = req.n, req.seed, req.scenario
    ok = (res.table["status"].to_numpy() == "ok") & (res.table["fault_sensor"].to_numpy() < 0)
    early = np.asarray(res.peaks.early, float)[ok]
    meta = dict(getattr(res, "meta", {}) or {})
    payload: dict[str, Any] = {
        "thresholds": [float(x) for x in tr.thresholds],
        "persistence": req.persistence,
        "far_target": req.far,
        "correction": req.correction,
        "confidence": req.confidence,
        "far_guarantee": tr.guarantee,
        "alpha_per_residual": tr.alpha_per_residual,
        "expected_far": tr.expected_far,
        "n": n,
        "n_used": tr.n_used,
        "seed": int(seed),
        "design_hash": getattr(design, "hash", None),
        "eval_start": meta.get("eval_start"),
        "horizon": meta.get("horizon"),
        "dt": meta.get("dt"),
        "dtype": meta.get("dtype"),
        "scenario": scenario or {},
        "training": tr.info,
        "onset_noise": {
            "mean": np.nanmean(early, axis=0).tolist() if early.size else None,
            "std": np.nanstd(early, axis=0, ddof=1).tolist() if len(early) > 1 else None,
            "split_at": tune_point.onset,
            "window": meta.get("early_window"),
            "what": "fault-free largest residual over the early window after a mid-flight split "
            "(normalizes the directional isolation rule)",
        },
        "versions": versions(),
        "detector": detector,
    }
    sensors = list(meta.get("sensors") or getattr(design, "sensors", []))
    if detector == Detector.GOS and sensors and f"cal_rmean_{sensors[0]}" in res.table:
        # the baselines' calibration, from these fault-free flights (lpvjax.sim.blocks.detector)
        payload["detector_calibration"] = calibrate(res.table, sensors) | {"n": int(n), "seed": int(seed)}
    elif detector != Detector.GOS:
        payload["detector_calibration"] = det_calibration
    return payload


def record_validation(
    payload: dict,
    res: Any,
    vres: Any,
    tr: Any,
    req: CheckedRequest,
    detector: str,
    p: int,
) -> None:
    """Fill ``payload`` with the held-out check of the thresholds ``tr`` tuned on ``res``: the ``validation``
    block (and the innovation test's ``textbook_gate``), the start-up check and the calibration curve."""
    val, gate = _validation(vres, tr, req.far, req.level, detector, p)
    if gate is not None:
        payload["textbook_gate"] = gate
    val["seed"] = req.validate_seed
    payload["validation"] = val
    record_startup(payload, vres)
    payload["calibration"] = calibration(
        res, vres, req.far, req.correction, req.min_exceed, req.confidence, req.level
    )


def _validation(
    vres: Any, tr: Any, far: float, level: float, detector: str, p: int
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The held-out flights' FAR at the tuned thresholds and its verdict (the ``validation`` block), and for
    the innovation test the textbook gate's FAR on the same flights (``textbook_gate``; else ``None``)."""
    val = th.validate_far(vres, tr.thresholds, far, level)
    gate = None
    if (
        detector == Detector.INNOVATION
    ):  # the textbook gate (PX4 EKF2 / ArduPilot EKF3: 5 standard deviations)
        g = th.validate_far(vres, np.full(p, TEXTBOOK_GATE), far, level)
        gate = {"gate": TEXTBOOK_GATE, **{k: g[k] for k in ("false_alarms", "n", "far", "lo", "hi")}}
    # cross-check the exact ppeak rule against the simulator's own alarm arrays
    al = np.asarray(vres.alarms.first_pre)[:, :, 0]
    ok = (vres.table["status"].to_numpy() == "ok") & (vres.table["fault_sensor"].to_numpy() < 0)
    val["alarm_array_false_alarms"] = int(np.isfinite(al[ok]).any(axis=1).sum())
    return val, gate


#: Targets of the calibration curve, as multiples of the tuned target (those the runs can support).
CALIBRATION_FACTORS = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0)


def calibration(
    res: Any,
    vres: Any,
    far: float,
    correction: str,
    min_exceed: int = 5,
    confidence: float | None = None,
    level: float = 0.95,
) -> list[dict]:
    """Achieved held-out FAR at several targets around ``far``: the thresholds are re-tuned on the same
    tuning flights for each target (no new simulation) and checked on the held-out flights.

    Returns
    -------
    list of dict
        ``target``, ``thresholds``, ``false_alarms``, ``n``, ``far``, ``lo``, ``hi``, ``verdict`` per
        target of ``CALIBRATION_FACTORS × far`` below 0.5 that the tuning runs support.
    """
    out = []
    p = int(np.asarray(res.peaks.ppeak_pre).shape[1])
    n = int(np.sum(res.table["status"].to_numpy() == "ok"))
    for f in CALIBRATION_FACTORS:
        t = float(far) * f
        if not 0 < t < 0.5:
            continue
        try:
            th.check_enough_runs(n, t, p, correction, min_exceed, confidence)
            tr = th.tune_thresholds(res, t, correction, min_exceed, confidence)
        except ConfigError:
            continue
        v = th.validate_far(vres, tr.thresholds, t, level)
        out.append(
            {
                "target": t,
                "thresholds": [float(x) for x in tr.thresholds],
                "false_alarms": v["false_alarms"],
                "n": v["n"],
                "far": v["far"],
                "lo": v["lo"],
                "hi": v["hi"],
                "verdict": v["verdict"],
            }
        )
    return out


def check_fixed_thresholds(
    d: dict,
    what: str,
    *,
    dt: float | None = None,
    persistence: tuple[int, ...] = (),
    detector: str | None = None,
) -> None:
    """Check that a thresholds payload fits the run that decides at it: detector, time step, persistence.

    Parameters
    ----------
    d : dict
        The payload (:func:`load_thresholds`).
    what : str
        Names the file in the message (e.g. ``"--thresholds thr.json"``).
    dt : float, optional
        The run's integration step (s); a file that records another ``dt`` is refused (its peaks and
        persistent alarms were counted in samples of its own step).
    persistence : tuple of int
        The run's persistence values; each must be the file's.
    detector : str, optional
        The detection statistic the run decides with; the file's must be the same.

    Raises
    ------
    ConfigError
        Naming the field of the file and what to change.
    """
    file_det = d.get("detector", Detector.GOS)
    if detector is not None and file_det != detector:
        raise ConfigError(
            f"{what}: the thresholds are of the {file_det!r} detector, not of {detector!r}: give "
            f"thresholds tuned for {detector!r} ('lpvjax tune'"
            + ("" if detector == Detector.GOS else f" --detector {detector}")
            + ")"
        )
    fdt = d.get("dt")
    if (
        dt is not None
        and isinstance(fdt, (int, float))
        and not math.isclose(float(fdt), float(dt), rel_tol=1e-9)
    ):
        raise ConfigError(
            f"{what}: tuned at dt = {fdt:g} s but the run uses dt = {dt:g} s (peaks and persistent "
            f"alarms depend on the step): re-tune at dt = {dt:g} s, or run at dt = {fdt:g} s"
        )
    bad = [k for k in persistence if k != d.get("persistence", 1)]
    if bad:
        raise ConfigError(
            f"{what}: tuned at persistence {d.get('persistence', 1)} but the run uses persistence "
            f"{bad[0]}: re-tune at that persistence, or use the file's"
        )


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """A thresholds payload read and checked once (:meth:`of` a :func:`load_thresholds` payload): what deciding
    at it needs, typed, and the whole payload for the reports and manifests.

    Attributes
    ----------
    values : ndarray (p,)
        One threshold per residual (or per baseline statistic).
    persistence : int
        Consecutive samples above threshold that raise an alarm.
    detector : str
        The :class:`~lpvjax.choices.Detector` tuned.
    onset_noise : tuple or None
        ``(mean, std)`` of the fault-free onset statistics (as recorded: lists), ``None`` when the payload has
        none (what the directional rule and the on-line supervisor need, :meth:`require_onset_noise`).
    payload : dict
        Every field of the payload (``thresholds`` as an ndarray).
    """

    values: np.ndarray
    persistence: int
    detector: str
    onset_noise: tuple[Any, Any] | None
    payload: dict[str, Any]

    @classmethod
    def of(cls, payload: dict[str, Any]) -> Thresholds:
        """The typed view of a checked payload (:func:`load_thresholds`)."""
        noise = payload.get("onset_noise") or {}
        has = noise.get("mean") is not None and noise.get("std") is not None
        return cls(
            values=payload["thresholds"],
            persistence=payload["persistence"],
            detector=payload.get("detector", Detector.GOS),
            onset_noise=(noise["mean"], noise["std"]) if has else None,
            payload=payload,
        )

    def require_onset_noise(self, who: str, fix: str) -> tuple[Any, Any]:
        """:attr:`onset_noise`, or a :class:`ConfigError` saying that ``who`` needs it and ``fix``."""
        if self.onset_noise is None:
            raise ConfigError(
                f"{who} needs the fault-free onset statistics that 'lpvjax tune' records (onset_noise); "
                f"the thresholds have none: {fix}"
            )
        return self.onset_noise


def write_thresholds(path: str | Path, payload: dict) -> None:
    """Write a thresholds payload atomically."""
    atomic_write_json(path, payload)


def load_thresholds(path: str | Path, design: Any | None = None) -> dict:
    """Read and check a thresholds file.

    Parameters
    ----------
    path : path
    design : Design, optional
        When given, the number of thresholds must equal its residual count;
        a different ``design_hash`` only warns (the file may have been
        tuned on an equivalent design).

    Returns
    -------
    dict
        The payload with ``thresholds`` as an ndarray; ``confidence``
        (``None``: FAR on target on average) and ``far_guarantee`` are
        filled in where the file does not give them.

    Raises
    ------
    ConfigError
        Missing file, bad JSON, missing/ill-typed fields, count mismatch, a validation block without
        ``verdict`` (made by an older lpvjax).
    """
    path = Path(path)
    try:
        d = json.loads(read_config_text(path, "thresholds file"))
    except FileNotFoundError:
        raise ConfigError(f"thresholds: file {path} not found; run 'lpvjax tune' first") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"thresholds: cannot read {path}: {' '.join(str(exc).split())}") from None
    if not isinstance(d, dict) or "thresholds" not in d:
        raise ConfigError(f"thresholds: {path} has no 'thresholds' list")
    thr = d["thresholds"]
    if (
        not isinstance(thr, list)
        or not thr
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in thr)
    ):
        raise ConfigError(f"thresholds: {path}: 'thresholds' must be a non-empty list of numbers")
    arr = np.asarray(thr, float)
    if np.any(~np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"thresholds: {path}: every threshold must be finite and > 0")
    pers = d.get("persistence", 1)
    d["persistence"] = check_int(pers, f"thresholds: {path}: persistence")
    if design is not None:
        p = design.p
        if arr.size != p:
            raise ConfigError(
                f"thresholds: {path} has {arr.size} thresholds but the design has {p} residuals"
            )
        h = d.get("design_hash")
        if h and getattr(design, "hash", None) and h != design.hash:
            warnings.warn(
                f"thresholds in {path} were tuned on design {h[:12]}..., not {design.hash[:12]}...",
                stacklevel=2,
            )
    d["thresholds"] = arr
    d.setdefault("confidence", None)  # a hand-written file: FAR on target on average
    d.setdefault("far_guarantee", th.guarantee_text(d.get("far_target", math.nan), d["confidence"]))
    val = d.get("validation")
    if isinstance(val, dict) and "verdict" not in val:
        raise ConfigError(
            f"thresholds: {path} was made by an older version of lpvjax (its validation has no verdict); "
            "re-run lpvjax tune"
        )
    return d
