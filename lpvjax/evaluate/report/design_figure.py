"""The design at a glance: which residual reacts to which sensor fault, how strongly, and what that predicts.

Read from the design's typed parts (:class:`lpvjax.design.file.Design`) and the sweep's tuned thresholds:

* the incidence matrix (Table 2): residual ``r¬s`` (the GOS member without sensor ``s``) reacts to a fault on
  every sensor but ``s``;
* the fault-to-residual gains of a bias ``b`` on sensor ``j``: at onset residual ``k`` jumps by ``V[k, j] |b|``
  (:func:`lpvjax.design.directions.fault_directions`: the kinematic filters' whitening at their steady gains,
  or the bank's feedthrough); the jump then decays as the filters absorb the bias, to a steady-state gain of
  zero for every pair (docs/paper-notes.md §19; :func:`steady_gains` computes it, :func:`half_lives` the decay
  of the kinematic filters), so a bias is detected on that transient;
* per sensor, the smallest bias whose onset jump alone reaches a tuned threshold, ``min_k tau_k / V[k, j]``
  over the residuals that react (noise-free: the prediction of the tuned scheme), and for a design with the
  IMU-driven residuals the matched-filter bound of :mod:`lpvjax.design.detectability` (no test on these
  sensors and this IMU detects a smaller bias with the target probability at the false-alarm target) --
  beside the sweep's measured minimum detectable bias (``mdf.csv``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from statistics import NormalDist
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import FormatStrFormatter

from ...choices import Detector, FaultType
from ...design import kinematic as kin
from ...design.detectability import bias_snr, imu_bias_snr, periodic_joint_filter
from ...design.directions import fault_directions
from ...sim.faults import IMU_TARGETS
from . import plots
from .common import VARIANT, detection_window, md_table, mdf_text, select_variant
from .plots import magnitude_unit, residual_label

__all__ = [
    "DesignGlance",
    "design_glance",
    "steady_gains",
    "half_lives",
    "threshold_reach",
    "bias_bound",
    "measured_mdf",
    "design_figure",
    "design_lines",
]


@dataclasses.dataclass(frozen=True)
class DesignGlance:
    """The numbers of the design view (rows: residuals ``r¬s``; columns: the faulty sensor).

    Attributes
    ----------
    sensors : list of str
    incidence : ndarray (p, p)
        1 where residual ``k`` reacts to a fault on sensor ``j``.
    onset_gain : ndarray (p, p)
        Jump of residual ``k`` at the onset of a unit bias on sensor ``j`` (residual units per fault unit).
    steady_gain : ndarray (p, p)
        Its steady-state (DC) value.
    half_life : ndarray (p,) or None
        Per sensor, seconds until the response to a bias on it has halved (kinematic filters: every residual's
        response is the onset gain times the same innovation of the sensor's filter); ``None`` for the bank.
    thresholds : ndarray (p,) or None
        The tuned thresholds (operating point), when known.
    reach : ndarray (p,)
        Per sensor, the smallest bias whose onset jump reaches a threshold of a reacting residual (NaN without
        thresholds; inf when no residual reacts).
    reach_residual : ndarray (p,) of int
        The residual that attains it (-1 when none).
    bound : ndarray (p,) or None
        The matched-filter bound per sensor (IMU-driven residuals only).
    snr_needed : float
        The matched-filter SNR the bound asks for, ``z_(1-far) + z_(target)``.
    window : float
        Seconds after onset over which the bound's SNR is summed.
    far, target : float
        The false-alarm and detection probabilities of the bound.
    imu_bound : ndarray (6, 2) or None
        Per IMU channel (:data:`lpvjax.sim.faults.IMU_TARGETS`), the smallest and largest over the yaws
        :data:`IMU_YAWS` of the bias whose bound SNR reaches ``snr_needed`` over ``window`` (NaN for the x and y
        gyros, which reach no filter of the model); ``None`` when not computed.
    bound_model : str
        The sensor model the bound is computed on, in words (the design's own: a sweep that flies other
        sensors has another bound).
    """

    sensors: list[str]
    incidence: np.ndarray
    onset_gain: np.ndarray
    steady_gain: np.ndarray
    half_life: np.ndarray | None
    thresholds: np.ndarray | None
    reach: np.ndarray
    reach_residual: np.ndarray
    bound: np.ndarray | None
    snr_needed: float
    window: float
    far: float
    target: float
    bound_model: str = ""
    imu_bound: np.ndarray | None = None


#: Seconds within which a bias's innovation must have halved to have a half-life.
STEADY_HORIZON = 120.0


def _kinematic_model(design: Any) -> dict[str, np.ndarray]:
    """The discrete model of the design's kinematic filters, at the step they are stored at (with the design's
    sensor suite, when it has one: its white noise, wander states and rates)."""
    kf = design.kinematic
    return kin.discrete_model(
        design.model.sensor_idx, design.model.Dd, kf.r_phys, kf.figure_dict(), kin.DESIGN_DT, kf.suite
    )


def bound_model(design: Any) -> tuple[dict[str, np.ndarray], Any]:
    """The kinematic model the bound is computed on and, for a design with a sensor suite, its periodic joint
    filter (:func:`lpvjax.design.detectability.periodic_joint_filter`; ``None``: single-rate)."""
    m = _kinematic_model(design)
    if design.kinematic.suite is None:
        return m, None
    timing = kin.timing(design.kinematic.suite, kin.DESIGN_DT)
    return m, periodic_joint_filter(m, [N for N, _ in timing], [L for _, L in timing])


def _periods(design: Any) -> list[int] | None:
    """Per sensor, samples between readings at :data:`~lpvjax.design.kinematic.DESIGN_DT` (None: single-rate)."""
    suite = design.kinematic.suite
    return None if suite is None else [n for n, _ in kin.timing(suite, kin.DESIGN_DT)]


def bound_model_text(design: Any) -> str:
    """The sensor model of the design's kinematic filters in words (what :func:`bias_bound` is computed on)."""
    kf = design.kinematic
    if kf is None:
        return ""
    f = kf.figure_dict()
    imu = f"accelerometer {f['accel_noise']:.2g} m/s²/√Hz"
    if kf.suite is None:
        units = sorted({magnitude_unit(n) for n in design.sensors})
        return (
            f"the design's sensor model: every sensor at every sample, {f['sensor_noise']:g} "
            f"{'/'.join(units)} white; {imu}"
        )
    cols = {c: i for i, c in enumerate(kin.SUITE_COLUMNS)}
    parts = []
    for name, row in zip(design.sensors, np.asarray(kf.suite, float)):
        T, lag, wander = row[cols["period"]], row[cols["lag"]], row[cols["wander"]]
        rate, u = ("every sample" if T == 0 else f"{1.0 / T:g} Hz"), magnitude_unit(name)
        parts.append(
            f"{name} {rate}"
            + (f", {lag:g} s lag" if lag > 0 else "")
            + f", {row[cols['white']]:.2g} {u} white"
            + (f", {wander:g} {u} wander ({row[cols['wander_tau']]:g} s)" if wander > 0 else "")
        )
    return "the design's sensor suite: " + "; ".join(parts) + f"; {imu}"


def _lifted(design: Any) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """Per sensor of a multi-rate design ``(N, A^N, K_j, C_j)``: its filter from one reading to the next
    (:func:`lpvjax.design.kinematic.lifted_channel`; each filter reads only its own sensor)."""
    m = _kinematic_model(design)
    K = np.asarray(design.kinematic.K, float)
    out = []
    for j, N in enumerate(_periods(design) or []):
        b, AN, _QN, Cj, _Rj = kin.lifted_channel(m, j, N)
        out.append((N, AN, K[b, j], Cj[0]))
    return out


def steady_gains(design: Any) -> np.ndarray:
    """``(p, p)``: the steady-state (DC) gain from a unit bias on sensor ``j`` (columns) to residual ``k`` (rows).

    Kinematic filters (steady gain ``K``): the innovation of a constant fault settles at
    ``nu* = (I - C (I - F)^-1 A K) f`` with ``F = A (I - K C)``, and residual ``k`` at ``||W_k nu*_-k||``.  The
    paper's bank: ``W^k [(I - C^k T2^k) + C^k N_i^-1 L^k_i] e_j`` at ``s = 0``, the largest over the vertices.
    """
    p = design.p
    G = np.zeros((p, p))
    if design.kinematic is not None and design.kinematic.suite is not None:
        # multi-rate filters: each reads only its own sensor, so a bias moves only its own innovation, whose
        # steady value at the readings is that of the lifted filter: nu* = 1 - C (I - F)^-1 A^N K
        nu = np.empty(p)
        for j, (_N, AN, Kj, Cj) in enumerate(_lifted(design)):
            F = AN @ (np.eye(len(AN)) - np.outer(Kj, Cj))
            nu[j] = 1.0 - Cj @ np.linalg.solve(np.eye(len(AN)) - F, AN @ Kj)
        W = np.asarray(design.kinematic.W, float)
        for k in range(p):
            keep = [j for j in range(p) if j != k]
            G[k, keep] = np.linalg.norm(W[k] * nu[keep], axis=0)
        return G
    if design.kinematic is not None:
        m = _kinematic_model(design)
        A, C, K = m["A"], m["C"], np.asarray(design.kinematic.K, float)
        F = A @ (np.eye(len(A)) - K @ C)
        nu = np.eye(p) - C @ np.linalg.solve(np.eye(len(A)) - F, A @ K)  # column j: nu* of a unit bias on j
        W = np.asarray(design.kinematic.W, float)
        for k in range(p):
            keep = [j for j in range(p) if j != k]
            G[k] = np.linalg.norm(W[k] @ nu[keep], axis=0)
            G[k, k] = 0.0
        return G
    for k, mem in enumerate(design.bank):
        W, Ck, T2 = (np.asarray(v, float) for v in (mem.W, mem.C, mem.T2))
        sel = list(mem.selection)
        for i in range(np.asarray(mem.N).shape[0]):
            try:
                z = np.linalg.solve(np.asarray(mem.N[i], float), np.asarray(mem.L[i], float))
            except np.linalg.LinAlgError:  # an integrator in the member: no steady state
                G[k, sel] = np.nan
                break
            M = W @ ((np.eye(len(sel)) - Ck @ T2) + Ck @ z)
            G[k, sel] = np.fmax(G[k, sel], np.linalg.norm(M, axis=0))
    return G


def half_lives(design: Any, horizon: float = STEADY_HORIZON) -> np.ndarray | None:
    """Per sensor ``j``, the seconds until the innovation of its kinematic filter after a unit bias on it,
    ``nu_j(t)`` (1 at onset), has fallen below 1/2: ``nu = f - C e``, ``e+ = A (e + K nu)``, ``e(0) = 0``
    (inf when not within ``horizon``); ``None`` for a design without the kinematic filters."""
    if design.kinematic is None:
        return None
    p = design.p
    if design.kinematic.suite is not None:  # the innovation is held between readings: it halves at one
        out = np.full(p, np.inf)
        for j, (N, AN, Kj, Cj) in enumerate(_lifted(design)):
            e = np.zeros(len(AN))
            for m in range(int(horizon / (N * kin.DESIGN_DT)) + 1):
                nu = 1.0 - Cj @ e
                if abs(nu) < 0.5:
                    out[j] = m * N * kin.DESIGN_DT
                    break
                e = AN @ (e + Kj * nu)
        return out
    m = _kinematic_model(design)
    A, C, K = m["A"], m["C"], np.asarray(design.kinematic.K, float)
    E = np.zeros((len(A), p))  # column j: the error response to a unit bias on j
    out = np.full(p, np.inf)
    for step in range(int(round(horizon / kin.DESIGN_DT))):
        nu = np.diag(np.eye(p) - C @ E)  # each bias's own innovation
        done = np.isinf(out) & (np.abs(nu) < 0.5)
        out[done] = step * kin.DESIGN_DT
        if np.isfinite(out).all():
            break
        E = A @ (E + K @ (np.eye(p) - C @ E))
    return out


def threshold_reach(
    onset_gain: np.ndarray, incidence: np.ndarray, thresholds: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per sensor ``j``: ``min_k tau_k / V[k, j]`` over the reacting residuals ``k`` (incidence 1, gain > 0), and
    the ``k`` that attains it (inf and -1 when none reacts)."""
    V = np.asarray(onset_gain, float)
    tau = np.asarray(thresholds, float).reshape(-1, 1)
    react = (np.asarray(incidence) > 0) & (V > 0)
    with np.errstate(divide="ignore"):
        b = np.where(react, tau / np.where(V > 0, V, 1.0), np.inf)
    k = np.argmin(b, axis=0)
    best = b[k, np.arange(b.shape[1])]
    return best, np.where(np.isfinite(best), k, -1)


def bias_bound(design: Any, far: float, target: float, window: float) -> tuple[np.ndarray, float] | None:
    """The matched-filter bound per sensor: the bias whose SNR over ``window`` seconds after onset
    (:func:`lpvjax.design.detectability.fault_snr`, linear in the bias) reaches ``z_(1-far) + z_(target)``; and
    that SNR.  ``None`` for a design without the IMU-driven residuals (the bound is of their model)."""
    if design.kinematic is None or not (0 < far < 1 and 0 < target < 1 and window > 0):
        return None
    needed = NormalDist().inv_cdf(1.0 - far) + NormalDist().inv_cdf(target)
    m, pf = bound_model(design)
    n = max(int(round(window / kin.DESIGN_DT)), 1)
    with np.errstate(divide="ignore"):
        return needed / bias_snr(m, n, periodic=pf), needed


#: Yaws (rad, hover) over which the bound of an IMU fault is given: body x and y turn between the world's axes.
IMU_YAWS = (0.0, math.pi / 4, math.pi / 2)


def imu_bias_bound(design: Any, far: float, target: float, window: float) -> np.ndarray | None:
    """``(6, 2)``: per IMU channel, the smallest and largest over :data:`IMU_YAWS` of the bias whose bound SNR
    over ``window`` seconds after onset (:func:`lpvjax.design.detectability.imu_bias_snr`, linear in the bias)
    reaches ``z_(1-far) + z_(target)``; NaN for the x and y gyros.  ``None`` as :func:`bias_bound`."""
    if design.kinematic is None or not (0 < far < 1 and 0 < target < 1 and window > 0):
        return None
    needed = NormalDist().inv_cdf(1.0 - far) + NormalDist().inv_cdf(target)
    m, pf = bound_model(design)
    n = max(int(round(window / kin.DESIGN_DT)), 1)
    snr = np.stack([imu_bias_snr(m, n, yaw, pf) for yaw in IMU_YAWS], axis=1)  # (6, yaws)
    with np.errstate(divide="ignore", invalid="ignore"):
        b = needed / snr
    return np.stack([b.min(axis=1), b.max(axis=1)], axis=1)


def design_glance(
    design: Any,
    thresholds: np.ndarray | None,
    far: float,
    target: float,
    window: float,
    imu: bool = False,
) -> DesignGlance:
    """The numbers of the design view of ``design`` at the tuned ``thresholds`` (see :class:`DesignGlance`;
    ``imu``: with the bound of the IMU's faults)."""
    inc = np.asarray(design.incidence, float)
    V = fault_directions(design)
    p = design.p
    if thresholds is None:
        reach, who = np.full(p, np.nan), np.full(p, -1)
    else:
        reach, who = threshold_reach(V, inc, np.asarray(thresholds, float))
    bb = bias_bound(design, far, target, window)
    return DesignGlance(
        sensors=list(design.sensors),
        incidence=inc,
        onset_gain=V,
        steady_gain=steady_gains(design),
        half_life=half_lives(design),
        thresholds=None if thresholds is None else np.asarray(thresholds, float),
        reach=reach,
        reach_residual=who,
        bound=None if bb is None else bb[0],
        snr_needed=math.nan if bb is None else bb[1],
        window=float(window),
        far=float(far),
        target=float(target),
        bound_model=bound_model_text(design),
        imu_bound=imu_bias_bound(design, far, target, window) if imu else None,
    )


def measured_mdf(mdf: pd.DataFrame, variant: dict) -> pd.DataFrame:
    """The GOS's minimum detectable positive bias per sensor (rows of ``mdf.csv``) of the loop ``variant``."""
    if mdf is None or not len(mdf):
        return pd.DataFrame()
    m = mdf[(mdf["fault_type"] == FaultType.BIAS) & (mdf["sign"] > 0)]
    if "detector" in m:
        m = m[m["detector"] == Detector.GOS]
    m = select_variant(m, variant, [k for k in VARIANT if k in m.columns])
    return m.sort_values("fault_sensor")


def _mdf_row(meas: pd.DataFrame, j: int) -> pd.Series | None:
    r = meas[meas["fault_sensor"] == j] if len(meas) else meas
    return r.iloc[0] if len(r) else None


def _steady_text(g: DesignGlance) -> str:
    """The largest steady-state gain in words (``n/a`` when a member has no steady state)."""
    if np.isnan(g.steady_gain).any():
        return "n/a (a residual generator with an integrator)"
    return f"{np.abs(g.steady_gain).max():.1g}"


def _absorbed(g: DesignGlance) -> bool:
    """Whether every steady-state gain vanishes (below 1e-6 of the largest onset gain)."""
    if np.isnan(g.steady_gain).any():
        return False
    return bool(np.abs(g.steady_gain).max() <= 1e-6 * max(float(np.abs(g.onset_gain).max()), 1e-300))


def plot_design(g: DesignGlance, meas: pd.DataFrame):
    """The figure: incidence, onset gains, and the predicted against the measured minimum detectable bias."""
    p, sensors = len(g.sensors), g.sensors
    rlab = [residual_label(k, sensors) for k in range(p)]
    fig, axs = plt.subplots(1, 3, figsize=(15.5, 4.6), gridspec_kw={"width_ratios": [1, 1.15, 1.5]})
    ax = axs[0]
    ax.imshow(g.incidence, cmap="Blues", vmin=0, vmax=2.2, aspect="auto")
    for k in range(p):
        for j in range(p):
            ax.text(j, k, "reacts" if g.incidence[k, j] else "–", ha="center", va="center", fontsize=8)
    ax.set_xticks(range(p), sensors)
    ax.set_yticks(range(p), rlab)
    ax.set_xlabel("faulty sensor")
    ax.set_ylabel("residual (GOS member without sensor s)")
    ax.set_title("Incidence: which residual reacts", fontsize=10)

    ax = axs[1]
    V = np.where(g.incidence > 0, g.onset_gain, np.nan)
    im = ax.imshow(V, cmap="viridis", aspect="auto")
    lo, hi = np.nanmin(V) if np.isfinite(V).any() else 0.0, np.nanmax(V) if np.isfinite(V).any() else 1.0
    for k in range(p):
        for j in range(p):
            bright = g.incidence[k, j] and (g.onset_gain[k, j] - lo) > 0.55 * (hi - lo)
            txt = f"{g.onset_gain[k, j]:.3g}" if g.incidence[k, j] else "0"
            dark = bright or not g.incidence[k, j]
            ax.text(j, k, txt, ha="center", va="center", fontsize=8, color="black" if dark else "white")
    ticks = [f"{s} ({magnitude_unit(s) or '-'})" for s in sensors]
    if g.half_life is not None:
        ticks = [f"{t}\nt½ {h:.2g} s" for t, h in zip(ticks, g.half_life)]
    ax.set_xticks(range(p), ticks, fontsize=8)
    ax.set_yticks(range(p), rlab)
    ax.set_xlabel(
        "unit bias on sensor (t½: the response's half-life)"
        if g.half_life is not None
        else "unit bias on sensor"
    )
    fig.colorbar(im, ax=ax, label="residual jump at onset per unit bias")
    ax.set_title(f"Residual jump at onset per unit bias (steady state: {_steady_text(g)})", fontsize=10)

    ax = axs[2]
    x = np.arange(p)
    if g.bound is not None:
        ax.plot(
            x - 0.12,
            g.bound,
            "v",
            color="0.45",
            ms=8,
            label=f"bound of any test (matched filter, {g.far:.0%} false alarms, P_D {g.target:g})",
        )
    if np.isfinite(g.reach).any():
        ax.plot(
            x,
            g.reach,
            "o",
            mfc="none",
            mec="tab:blue",
            mew=1.8,
            ms=9,
            label="predicted: onset jump reaches a tuned threshold",
        )
    shown = False
    for j in range(p):
        r = _mdf_row(meas, j)
        if r is None:
            continue
        lab = None if shown else f"measured minimum detectable bias (P_D {g.target:g}, interval)"
        if r["status"] == "fitted":
            lo, hi = float(r["mdf_lo"]), float(r["mdf_hi"])
            ax.errorbar(
                [j + 0.12],
                [float(r["mdf"])],
                yerr=[[float(r["mdf"]) - lo], [hi - float(r["mdf"])]],
                fmt="s",
                color="k",
                capsize=3,
                label=lab,
            )
        elif r["status"] == "between grid points":
            ax.vlines(j + 0.12, float(r["mdf_lo"]), float(r["mdf_hi"]), color="k", lw=3, label=lab)
        elif r["status"] in ("above grid", "below grid"):
            up = r["status"] == "above grid"
            y = float(r["max_magnitude"] if up else r["min_magnitude"])
            ax.plot([j + 0.12], [y], "^" if up else "v", color="k", ms=8, label=lab)
        else:
            continue
        shown = True
    ax.set_yscale("log")
    plain = FormatStrFormatter("%g")  # picklable: the figure is drawn by a render worker
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(plain)
    ax.tick_params(axis="y", which="minor", labelsize=7)
    ax.set_xticks(x, [f"{s} ({magnitude_unit(s) or '-'})" for s in sensors])
    ax.set_xlim(-0.6, p - 0.4)
    ax.set_ylabel("smallest detectable bias (the sensor's unit)")
    ax.set_title("Minimum detectable bias: predicted and measured", fontsize=10)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, frameon=False)
    fig.tight_layout()
    return fig


def _loop_thresholds(run: Any, variant: dict) -> np.ndarray | None:
    """The operating thresholds of the GOS loop ``variant`` (column 0 of a recorded point's grid)."""
    for inp in (getattr(run, "point_inputs", None) or {}).values():
        pt = inp.point
        if pt.detector == Detector.GOS and all(
            str(getattr(pt, k)) == str(variant[k])
            for k in ("design", "persistence", "variant", "threshold_scale")
        ):
            return np.asarray(inp.thresholds, float)[:, 0]
    return None


def glance_of(run: Any, variant: dict | None) -> tuple[str, DesignGlance] | None:
    """The design of the loop ``variant`` (else the sweep's first design) and its :class:`DesignGlance`."""
    designs = getattr(run, "designs", None) or {}
    if not designs:
        return None
    name = str(variant["design"]) if variant and variant["design"] in designs else next(iter(designs))
    design = designs[name]
    spec = run.spec
    thr = _loop_thresholds(run, variant) if variant else None
    win = detection_window(run.decided, spec.after_end)  # the detection interval: the bound's window
    far = float(spec.far) if getattr(spec, "far", None) else 0.01
    imu = bool((run.decided["fault_sensor"] >= design.p).any()) if "fault_sensor" in run.decided else False
    return name, design_glance(
        design, thr, far, float(spec.detection_target), win if math.isfinite(win) else 0.0, imu
    )


def design_figure(
    run: Any, variant: dict | None, mdf: pd.DataFrame, figdir: Path, files: list[Path]
) -> tuple[list[tuple[str, str]], DesignGlance | None, pd.DataFrame]:
    """Draw ``figures/design.png`` (appended to ``files``): ``([(caption, path)], glance, measured MDF rows)``."""
    got = glance_of(run, variant)
    if got is None:
        return [], None, pd.DataFrame()
    name, g = got
    meas = measured_mdf(mdf, variant) if variant else pd.DataFrame()
    fig = plot_design(g, meas)
    files += plots.save_figure(fig, figdir / "design")
    bound = (
        f"; grey triangles, the bound of any test on {g.bound_model} (matched-filter SNR over the "
        f"{g.window:g} s after onset reaching z(1−{g.far:g}) + z({g.target:g}) = {g.snr_needed:.3g}, "
        "lpvjax.design.detectability; a sweep that flies other sensors has another bound)"
        if g.bound is not None
        else ""
    )
    cap = (
        f"The design at a glance (design {name}). Left: the incidence matrix — residual r¬s, the GOS member "
        "without sensor s, reacts to a fault on every other sensor. Middle: the jump of each residual at the "
        "onset of a unit bias (the residual generator's fault directions); its steady-state gain, largest over "
        f"every pair: {_steady_text(g)}"
        + (
            " (the jump decays as the filters absorb the bias: a bias is detected on that transient)"
            if _absorbed(g)
            else ""
        )
        + ". Right, per sensor: blue "
        "circles, the smallest bias whose onset jump alone reaches a tuned threshold (min over the reacting "
        "residuals of τ / gain; no noise)"
        + bound
        + "; black, the sweep's measured minimum detectable bias with its interval (mdf.csv; a bar: between "
        'grid points; a triangle: beyond the grid). The numbers are in the section "The design"'
    )
    return [(cap, "figures/design.png")], g, meas


def design_lines(name: str | None, g: DesignGlance | None, meas: pd.DataFrame) -> list[str]:
    """The section "The design": the gains and the predicted against the measured minimum detectable bias."""
    if g is None:
        return []
    p, sensors = len(g.sensors), g.sensors
    L = ["## The design\n"]
    L.append(
        f"Design {name or ''}: residual r¬s (the GOS member without sensor s) reacts to a fault on every sensor "
        "but s (incidence). A bias b on sensor j makes residual k jump by V[k, j]·|b| at onset; its "
        f"steady-state effect is {_steady_text(g)} (largest over every pair)"
        + (
            ": the jump decays as the filters absorb the bias, so a bias is detected on that transient "
            "(its half-life per sensor below).\n"
            if _absorbed(g)
            else ".\n"
        )
    )
    gains = pd.DataFrame(
        {
            "residual": [residual_label(k, sensors) for k in range(p)],
            **{
                f"bias on {s} ({magnitude_unit(s) or '-'})": [
                    f"{g.onset_gain[k, j]:.3g}" if g.incidence[k, j] else "– (insensitive)" for k in range(p)
                ]
                for j, s in enumerate(sensors)
            },
        }
    )
    L.append("Onset gain V[k, j] (residual jump per unit bias):\n")
    L.append(md_table(gains) + "\n")
    rows = []
    for j, s in enumerate(sensors):
        unit = magnitude_unit(s)
        r = _mdf_row(meas, j)
        k = int(g.reach_residual[j])
        reach = (
            "n/a"
            if not np.isfinite(g.reach[j])
            else f"{g.reach[j]:.3g} {unit} ({residual_label(k, sensors)})"
        )
        ratio = (
            f"{float(r['mdf']) / g.reach[j]:.2f}"
            if r is not None and r["status"] == "fitted" and np.isfinite(g.reach[j])
            else "–"
        )
        rows.append(
            {
                "sensor": s,
                "response half-life": "n/a" if g.half_life is None else f"{g.half_life[j]:.3g} s",
                "predicted: onset jump reaches τ (residual)": reach,
                "bound of any test": "n/a (IMU-driven residuals only)"
                if g.bound is None
                else f"{g.bound[j]:.3g} {unit}",
                f"measured MDF (P_D ≥ {g.target:g})": "–" if r is None else mdf_text(r, unit),
                "measured / predicted": ratio,
            }
        )
    L.append(
        "Smallest detectable positive bias per sensor: predicted from the design and the tuned thresholds "
        "(τ / V, the reacting residual with the smallest), "
        + (
            f"the matched-filter bound of any test on {g.bound_model} (SNR over {g.window:g} s after onset ≥ "
            f"z(1−{g.far:g}) + z({g.target:g}) = {g.snr_needed:.3g}; docs/faults.md §3; a sweep that flies other "
            "sensors has another bound), "
            if g.bound is not None
            else ""
        )
        + "and the sweep's measured minimum detectable bias (mdf.csv):\n"
    )
    L.append(md_table(pd.DataFrame(rows)) + "\n")
    return L + _imu_lines(g, meas)


def _ratio_text(measured: float, lo: float, hi: float) -> str:
    """``measured`` over a bound's range ``[lo, hi]``: one ratio, or the range of ratios (``1.3–2.2``)."""
    a, b = measured / hi, measured / lo
    return f"{b:.2f}" if b / a < 1.005 else f"{a:.2f}–{b:.2f}"


def _imu_lines(g: DesignGlance, meas: pd.DataFrame) -> list[str]:
    """The bound of the IMU's faults per channel beside the measured minimum detectable bias."""
    if g.imu_bound is None:
        return []
    p, rows = len(g.sensors), []
    for c, name in enumerate(IMU_TARGETS):
        unit = magnitude_unit(name)
        lo, hi = g.imu_bound[c]
        if not np.isfinite(lo):
            bound = "n/a (reaches no filter of the model)"
        elif hi / lo < 1.005:
            bound = f"{lo:.3g} {unit}"
        else:
            bound = f"{lo:.3g}–{hi:.3g} {unit}"
        r = _mdf_row(meas, p + c)
        rows.append(
            {
                "IMU channel": name,
                f"bound of any test (yaw {', '.join(f'{math.degrees(y):g}' for y in IMU_YAWS)}°)": bound,
                f"measured MDF (P_D ≥ {g.target:g})": "–" if r is None else mdf_text(r, unit),
                "measured / bound": _ratio_text(float(r["mdf"]), lo, hi)
                if r is not None and r["status"] == "fitted" and np.isfinite(lo)
                else "–",
            }
        )
    return [
        "Smallest detectable positive bias per channel of the IMU (body axes; every filter reads the IMU, so no "
        "residual stays quiet for it): the matched-filter bound of any test on the same model, a bias on the "
        f"filters' input at hover over {g.window:g} s after onset, smallest–largest over the yaws (a body-x or "
        "body-y bias moves the world x or y channel by the yaw's cosine and sine; the filters' bias states absorb "
        "a constant one, so its SNR saturates: docs/faults.md §6), beside the sweep's measured minimum detectable "
        "bias. The x and y gyros act only through the attitude estimate, which the model does not hold:\n",
        md_table(pd.DataFrame(rows)) + "\n",
    ]
