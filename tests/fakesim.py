"""A tiny stand-in of the simulator's SimResult for evaluation tests (no JAX).

Residual peaks: fault-free peaks are exponential with a common factor (the
shared disturbance); a fault on sensor k raises every residual except k by
``gain * |magnitude|``.  Alarm arrays follow the ppeak rule exactly
(``first alarm < inf`` iff ``ppeak > threshold``), with the first alarm time
later for peaks closer to the threshold.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from lpvjax.design.file import Design
from lpvjax.design.parts import ControllerDesign, LPVDesign, MemberDesign, ObserverDesign
from lpvjax.sim.results import SimResult, from_flat

P = 4
SENSORS = ["x", "y", "z", "psi"]
INCIDENCE = 1 - np.eye(P, dtype=int)


def _fake_parts() -> dict:
    """The parts of a small design: zero model and gains, GOS members whose onset jump is 1 on every sensor
    they use (fault directions ``1 - I``), the incidence matrix ``1 - I``."""
    n, m, q, h, nk = 12, 4, 1, 1, 2
    z = np.zeros
    model = LPVDesign(
        psi_vertices=z(h),
        sigma=np.array(0.8),
        A=z((h, n, n)),
        B=z((h, n, m)),
        R=z((h, n, q)),
        C=z((P, n)),
        Dd=z((P, q)),
        Ct=z((P, n)),
        Dt=z((P, q)),
        sensor_idx=np.array([0, 1, 2, 3]),
        tracked_idx=np.array([0, 1, 2, 3]),
        u_eq=z(m),
    )
    observer = ObserverDesign(
        N=z((h, n, n)),
        G=z((h, n, m)),
        L=z((h, n, P)),
        T2=z((n, P)),
        W=np.eye(P),
        Bd=z((h, n, q)),
        Cr=z((P, n)),
        Dr=z((P, q)),
        gamma=np.array(0.5),
        P=np.eye(n),
        disk=np.array([-0.5, 0.5]),
    )
    bank = tuple(
        MemberDesign(
            N=z((h, nk, nk)),
            G=z((h, nk, m)),
            L=z((h, nk, P - 1)),
            T2=z((nk, P - 1)),
            W=np.eye(P - 1),
            C=z((P - 1, nk)),
            Q=z((n, nk)),
            sensors=np.array([j for j in range(P) if j != k]),
            Bd=z((h, nk, q)),
            Cr=z((P - 1, nk)),
            Dr=z((P - 1, q)),
            gamma=np.array(0.1 * (k + 1)),
            P=np.eye(nk),
        )
        for k in range(P)
    )
    nt = n + P
    controller = ControllerDesign(K=z((h, m, nt)), Acl=z((h, h, nt, nt)), alpha=np.array(1.5), X=np.eye(nt))
    return dict(model=model, observer=observer, bank=bank, incidence=INCIDENCE.copy(), controller=controller)


class FakeDesign(Design):
    """A small real :class:`~lpvjax.design.file.Design` (zero gains) named by ``tag``."""

    def __init__(self, tag: str = "A"):
        meta = {
            "gamma": 0.5,
            "gamma_c": 1.2,
            "bank": [{"excluded": s, "gamma": 0.1 * (i + 1)} for i, s in enumerate(SENSORS)],
            "sensors": SENSORS,
            "tracked": SENSORS,
            "config": {"sensors": SENSORS, "tracked": SENSORS, "coordinates": "heading", "params": {}},
        }
        super().__init__(meta=meta, **_fake_parts())
        self.tag = tag

    @property
    def hash(self) -> str:  # type: ignore[override]
        return f"fake-design-{self.tag}"


def fake_runner(
    design,
    point,
    n,
    seed,
    thresholds,
    scenario,
    gain: float = 6.0,
    calls: list | None = None,
    calibration: dict | None = None,
    dtype: str = "float64",
):
    # dtype: taken as the real runner takes it (a sweep always tells the real runner's place), not used
    if calls is not None:
        calls.append(point)
    detector = getattr(point, "detector", "gos")
    if detector != "gos":  # a baseline: needs its calibration, responds on every statistic, half as strongly
        assert calibration is not None and {"r_mean", "r_std", "innov_rms"} <= set(calibration)
        gain = 0.5 * gain
    horizon = float(scenario.get("horizon", 30.0))
    eval_start = float(scenario.get("eval_start", 2.0))
    rng = np.random.default_rng(seed)  # common random numbers across points
    common = rng.exponential(0.3, size=(n, 1))
    pre = rng.exponential(1.0, size=(n, P)) + common
    post_noise = rng.exponential(1.0, size=(n, P)) + common
    faulty = point.fault_sensor >= 0
    split = faulty or math.isfinite(point.onset)  # a fault-free twin with an onset: windows split there
    onset = point.onset if split else math.inf
    post = post_noise.copy()
    if faulty:
        shift = (
            gain
            * abs(point.magnitude)
            * (1 - np.eye(P)[point.fault_sensor] if detector == "gos" else np.ones(P))
        )
        post = post + shift[None, :]
    if not split:
        # an unsplit flight is both halves in one window (as in the simulator, splitting never changes the
        # whole-flight peak)
        pre = np.maximum(pre, post_noise)
        post[:] = np.nan
    status = np.array(["ok"] * n, dtype=object)
    if faulty and abs(point.magnitude) > 5:
        status[:2] = "diverged"
    thr = np.asarray(thresholds, float)  # (P, J)
    pre_end = onset if split else horizon
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio_pre = pre[:, :, None] / thr[None]
        ratio_post = post[:, :, None] / thr[None]
        fa_pre = np.where(ratio_pre > 1, eval_start + (pre_end - eval_start) / ratio_pre**4, np.inf)
        fa_post = (
            np.where(ratio_post > 1, onset + 0.05 + 0.5 / ratio_post, np.inf)
            if split
            else np.full_like(fa_pre, np.inf)
        )
    early = np.where(np.isfinite(post), 0.8 * post, np.nan)  # the onset response (a share of the post peak)
    tab = {
        "realization": np.arange(n),
        "fault_sensor": point.fault_sensor if faulty else -1,
        "fault_type": point.fault_type if faulty else "none",
        "magnitude": point.magnitude if faulty else 0.0,
        "onset": onset if faulty else math.inf,
        "end": math.inf,
        "split": onset,
        "status": status,
    }
    for k in range(P):
        tab[f"r{k}_peak_pre"] = pre[:, k] * 1.1
        tab[f"r{k}_peak_post"] = post[:, k] * 1.1
        tab[f"r{k}_ppeak_pre"] = pre[:, k]
        tab[f"r{k}_ppeak_post"] = post[:, k]
        tab[f"r{k}_early"] = early[:, k]
        tab[f"r{k}_tpeak_pre"] = np.full(n, np.nan)  # no start-up transient
    for j, s in enumerate(SENSORS):  # the detector calibration moments (lpvjax.sim.blocks.detector)
        tab[f"cal_rmean_{s}"] = np.full(n, 0.1 * (j + 1))
        tab[f"cal_rsq_{s}"] = np.full(n, 0.02 * (j + 1) ** 2)
        tab[f"cal_isq_{s}"] = np.full(n, 0.04)
    for s in SENSORS:
        base = rng.uniform(0.01, 0.02, n)
        tab[f"track_{s}_rmse_pre"] = base
        tab[f"track_{s}_rmse_post"] = base + (0.1 * abs(point.magnitude) if faulty else np.nan)
        tab[f"track_{s}_peak_pre"] = 3 * base
        tab[f"track_{s}_peak_post"] = 3 * tab[f"track_{s}_rmse_post"]
    # the alarm-anchored onset response: the noise of a column that alarmed first before onset; when it alarmed
    # after, half the post peak plus fresh noise (the window starts later, part of the jump is gone: fewer correct
    # than the onset-anchored one); NaN if never (drawn last: the other draws are as before)
    late = rng.exponential(1.0, size=(n, P))
    any_pre = np.isfinite(fa_pre).any(axis=1, keepdims=True)
    any_post = np.isfinite(fa_post).any(axis=1, keepdims=True)
    after = (0.5 * np.nan_to_num(post) + late)[:, :, None]
    anchored = np.where(any_pre, 0.8 * pre[:, :, None], np.where(any_post, after, np.nan))
    alarms = {
        "thresholds": thr,
        "first_alarm_pre": fa_pre,
        "first_alarm_post": fa_post,
        "alarm_time_pre": np.zeros_like(fa_pre),
        "early_alarm": anchored,
    }
    meta = {
        "persistence": point.persistence,
        "eval_start": eval_start,
        "horizon": horizon,
        "dt": 0.01,
        "seed": seed,
        "n": n,
        "realizations_per_s": 1e4,
        "tracked": SENSORS,
        "sensors": SENSORS,
    }
    return from_flat(pd.DataFrame(tab), alarms, meta)


def as_result(table: pd.DataFrame, thresholds=None, alarms: dict | None = None) -> SimResult:
    """A SimResult from a flat table (``r{k}_*`` columns; ``split`` from ``onset`` when missing; the
    statistics a table leaves out NaN; no alarm-anchored onset response (``alarms.early`` None) unless
    ``alarms`` has one)."""
    t = table.copy()
    if "split" not in t.columns:
        t["split"] = t["onset"] if "onset" in t.columns else math.inf
    p = 0
    while f"r{p}_ppeak_pre" in t.columns:
        p += 1
    for k in range(p):
        for c in ("peak_pre", "peak_post", "ppeak_post"):
            if f"r{k}_{c}" not in t.columns:
                t[f"r{k}_{c}"] = t[f"r{k}_ppeak_pre"] if c == "peak_pre" else np.nan
        for c in ("early", "tpeak_pre"):
            if f"r{k}_{c}" not in t.columns:
                t[f"r{k}_{c}"] = np.nan
    n = len(t)
    thr = np.ones((p, 1)) if thresholds is None else np.asarray(thresholds, float).reshape(p, -1)
    al = alarms or {
        "thresholds": thr,
        "first_alarm_pre": np.full((n, p, thr.shape[1]), np.inf),
        "first_alarm_post": np.full((n, p, thr.shape[1]), np.inf),
        "alarm_time_pre": np.zeros((n, p, thr.shape[1])),
    }
    res = from_flat(t, {"early_alarm": np.full((n, p, thr.shape[1]), np.nan)} | al, {"tracked": []})
    if "early_alarm" not in al:
        res = dataclasses.replace(res, alarms=res.alarms._replace(early=None))
    return res


#: A small sweep spec run by the sweep and compare tests with :func:`fake_runner`.
SPEC = """\
[sweep]
name = "t"
n = 40
seed = 3

[thresholds]
far = 0.05
tune_n = 400
validate_n = 400

[scenario]
horizon = 30.0
eval_start = 2.0

[grid]
magnitude = [0.1, 0.3, 1.0]
sensor = ["x", 2]
onset = [10.0]
"""


def dying_runner(design, point, n, seed, thresholds, scenario, marker: str = ""):
    """:func:`fake_runner`, except that the first faulty point of magnitude 0.3 kills its own process (a Dask
    worker lost mid-point); ``marker`` (created atomically) makes it happen once across processes."""
    import os

    if point.fault_sensor >= 0 and point.magnitude == 0.3:
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            pass
        else:
            os._exit(3)
    return fake_runner(design, point, n, seed, thresholds, scenario)


def broken_runner(design, point, n, seed, thresholds, scenario):
    """:func:`fake_runner`, except that points of magnitude 1.0 are a deliberate error (a ConfigError)."""
    from lpvjax.errors import ConfigError

    if point.magnitude == 1.0:
        raise ConfigError("simulator: boom")
    return fake_runner(design, point, n, seed, thresholds, scenario)


def fake_points(design, points, n, seed, thresholds, scenario, calibration=None):
    """The one-pass counterpart of :func:`fake_runner` (points equal but for ``detector``): each point's result."""
    return [
        fake_runner(
            design, p, n, seed, t, scenario, **({"calibration": calibration} if p.detector != "gos" else {})
        )
        for p, t in zip(points, thresholds)
    ]


def one_pass_runner(*a, **k):
    """:func:`fake_runner`, with :func:`fake_points` as its one-pass counterpart (module level: Dask pickles it)."""
    return fake_runner(*a, **k)


one_pass_runner.points = fake_points
