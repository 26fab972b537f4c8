"""Reproduce the paper's Figures 4-8 and its signature example from full simulator traces.

Fig. 4 scheduling functions, Fig. 5 estimation errors, Fig. 6 fault-free tracking, Fig. 7 normalized
residuals with the two induced faults (a-d, e), Fig. 8 faulty tracking.  One realization each of the
built-in scenarios ``paper-fault-free`` and ``paper-faulty``; residuals are normalized by thresholds
tuned on fault-free flights (or a given thresholds file).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ...choices import Correction, EstimateInit, InputRotation, Rule
from ...design.model import STATE_NAMES
from ...errors import ConfigError
from ...io import atomic_write_json, atomic_write_text, versions
from ...progress import Reporter, ambient, reporting
from ...sim import BUILTIN, SimOptions, load_scenario, simulate
from ...sim.scenarios import PAPER_BIAS, PAPER_REFERENCE
from ..decisions.isolation import decide, decision_label, directional_inputs
from ..decisions.tune import TuneRequest, tune
from ..stats.intervals import wilson_interval
from .plots import residual_label, save_figure, sensor_unit

__all__ = ["reproduce", "check_horizon"]


def check_horizon(horizon: float) -> None:
    """The figures' flights must outlast the faulty scenario's y-bias onset (ConfigError otherwise)."""
    if not float(horizon) > PAPER_BIAS["onset"]:
        raise ConfigError(
            f"horizon: {float(horizon):g} s ends before the paper's y-bias onset "
            f"{PAPER_BIAS['onset']:g} s; use a horizon above it (default 60)"
        )


#: Units of the physical states (Eq. 1), for the axes.
STATE_UNITS = {
    "x": "m",
    "y": "m",
    "z": "m",
    "psi": "rad",
    "theta": "rad",
    "phi": "rad",
    "u": "m/s",
    "v": "m/s",
    "w": "m/s",
    "p": "rad/s",
    "q": "rad/s",
    "r": "rad/s",
}


def compile_once(log: Callable[[str], None]) -> Callable[[str], None]:
    """``log`` that passes the simulator's first "compiling ..." line and drops the later ones: the paper's
    runs (tuning, validation, the two traced flights) compile a simulator each, and four "compiling
    (one-time)" lines read as a bug."""
    seen = [False]

    def say(message: str) -> None:
        if message.startswith("compiling"):
            if seen[0]:
                return
            seen[0] = True
            message = message.replace(
                "compiling (one-time,", "compiling the simulators (once per flight shape, first"
            )
        log(message)

    return say


def reproduce(
    design: Any,
    out: str | Path,
    thresholds: np.ndarray | None = None,
    seed: int = 0,
    window: float = 2.0,
    horizon: float = 60.0,
    tune_n: int = 400,
    design_path: str | None = None,
    thresholds_file: str | None = None,
    onset_noise: tuple | None = None,
    signature_n: int = 200,
) -> dict:
    """Write fig4.png ... fig8.png, signature.md, notes.md and run.json into ``out``; return the signature
    summary.

    Reports to the enclosing :func:`lpvjax.progress.reporting` block (silent outside one): a line per stage,
    the simulator's first "compiling ..." line (:func:`compile_once`) and a progress bar over the tuning
    flights.

    Parameters
    ----------
    design : Design
    out : path
    thresholds : ndarray (p,), optional
        Normalization thresholds; default: tuned on ``tune_n`` fault-free flights (5 % per flight).
    seed : int
    window : float
        Isolation decision window (s).
    horizon : float
        Flight length (s) of the figures and of the tuning flights (default 60, the paper's). The
        faulty scenario's y bias starts at 45 s, so ``horizon`` must exceed 45.
    tune_n : int
        Fault-free tuning flights (default 400; at least 100 for the 5 % target).
    design_path, thresholds_file : str, optional
        Where the design and the thresholds came from (recorded in ``run.json``).
    onset_noise : (mean, std), optional
        Fault-free onset statistics of given ``thresholds`` (the directional rule's normalization; tuned
        thresholds bring their own).  Without them only the paper's peak-signature rule decides.
    signature_n : int
        Flights (seeds ``seed`` ... ``seed + signature_n - 1``, flight 0 being the figures' flight) over which
        each fault's isolation outcome is counted, with Wilson intervals: one flight's signature is one draw.
        0: the one flight only.

    Returns
    -------
    dict
        ``signature``, ``isolated``, ``detection_time``, ``thresholds``, ``files`` and ``fig4``
        (``t``, ``psi_s`` the yaw the scheduling used -- the yaw observer's estimate in the default loop --,
        ``rho`` (K, h) the plotted scheduling curves).
    """
    say = compile_once(ambient().say)
    lines = ambient().replace(log=say, bar=None)  # every run's lines through the one compile_once
    out = Path(out)
    check_horizon(horizon)
    sensors, tracked = list(design.sensors), list(design.tracked)
    tuned = thresholds is None
    if tuned:
        with reporting(lines):
            thresholds, onset_noise = _tuned_normalization(design, tune_n, seed, horizon)
    thresholds = np.asarray(thresholds, float)
    opts = SimOptions(n=1, seed=seed, persistence=1, traces=1, horizon=float(horizon))
    say("paper: one fault-free and one faulty flight with full traces")
    with reporting(lines.replace(progress=False)):  # one flight each: no bar
        free = simulate(design, load_scenario("paper-fault-free"), opts, thresholds=thresholds)
        faulty = simulate(design, load_scenario("paper-faulty"), opts, thresholds=thresholds)
    say("paper: figures")
    assert free.traces is not None and faulty.traces is not None  # traces=1
    files, fig4 = _fig4(free, out)
    files += _fig5(free.traces, out)
    files += _tracking_figures(free.traces, faulty.traces, tracked, out)
    files += _fig7(free.traces["t"], faulty.traces, thresholds, sensors, out)
    sig, dy, directional = _signature_example(design, faulty, opts, thresholds, window, onset_noise)
    if signature_n > 0:
        say(f"paper: the signature example's outcomes over {signature_n} flights")
        with reporting(lines.replace(progress=False)):
            sig["outcomes"] = signature_outcomes(
                design, opts.replace(n=int(signature_n), traces=0), thresholds, window, onset_noise
            )
    _write_signature(out, sig, dy, window, sensors, directional)
    _write_notes(out, design, sig, free.traces, tuned, tune_n, horizon)
    files += [out / "signature.md", out / "notes.md"]
    atomic_write_json(
        out / "run.json",
        {
            "command": "paper",
            "seed": int(seed),
            "horizon": float(horizon),
            "window": float(window),
            "tune_n": int(tune_n) if tuned else None,
            "thresholds": [float(x) for x in thresholds],
            "thresholds_source": "tuned (5 % per flight, joint)" if tuned else (thresholds_file or "given"),
            "design": design_path,
            "design_hash": getattr(design, "hash", None),
            "sensors": sensors,
            "signature": sig,
            "signature_n": int(signature_n),
            "versions": versions(),
        },
    )
    files.append(out / "run.json")
    return sig | {"files": [str(f) for f in files], "thresholds": thresholds.tolist(), "fig4": fig4}


def _tuned_normalization(
    design: Any, tune_n: int, seed: int, horizon: float
) -> tuple[np.ndarray, tuple | None]:
    """Thresholds tuned to 5 % false alarms per flight on the figures' maneuvers, and their onset statistics."""
    ambient().say(f"paper: tuning normalization thresholds ({tune_n} fault-free flights, 5 % per flight)")
    # tuned on the same maneuvers as the figures (paper-like set points), without faults
    # (the paper's x_hat(0), as in the paper-* scenarios, paper-notes §21)
    request = TuneRequest(
        tune_n,
        seed + 1,
        0.05,
        validate_n=0,
        correction=Correction.JOINT,
        scenario={
            "horizon": float(horizon),
            "reference": PAPER_REFERENCE,
            "estimate_init": EstimateInit.FIXED,
        },
    )
    payload = tune(design, request)
    on = payload.get("onset_noise") or {}
    return np.asarray(payload["thresholds"]), (
        (on["mean"], on["std"]) if on.get("mean") and on.get("std") else None
    )


def _fig4(free: Any, out: Path) -> tuple[list[Path], dict]:
    """Fig. 4, the scheduling functions of the fault-free flight: its files and the plotted curves."""
    tf = free.traces
    t = tf["t"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    rho_lines = [ax.plot(t, tf["rho"][0, :, i], label=f"ρ{i + 1}")[0] for i in range(tf["rho"].shape[-1])]
    fig4 = {
        "t": np.asarray(t, float),
        "psi_s": np.asarray(tf["psi_s"][0], float),
        "rho": np.stack([np.asarray(ln.get_ydata(), float) for ln in rho_lines], axis=-1),
    }
    ax.set_xlabel("t (s)")
    ax.set_ylabel("scheduling weight ρ_i(ψ_s) (1)")
    ax.legend()
    # psi_s: the yaw the scheduling used -- the yaw observer's estimate in the default loop, the measured
    # yaw with input_rotation = "measured" (paper-notes §4, §24)
    src = (
        "the yaw observer's estimate"
        if free.meta["scenario"]["input_rotation"] == InputRotation.YAW_OBSERVER
        else "the measured yaw"
    )
    ax.set_title(f"Fig. 4 scheduling functions (of {src}, ψ_s)")
    return save_figure(fig, out / "fig4", formats=("png",)), fig4


def _estimation_error(tf: dict) -> np.ndarray:
    """The fault-free flight's state estimation error ``x - x_hat`` (K, n)."""
    return tf["x"][0] - tf["xhat"][0]


def _fig5(tf: dict, out: Path) -> list[Path]:
    """Fig. 5, the state estimation errors of the fault-free flight."""
    t = tf["t"]
    fig, axs = plt.subplots(3, 4, figsize=(12, 7), sharex=True)
    err = _estimation_error(tf)
    for i, ax in enumerate(axs.flat):
        name = STATE_NAMES[i]
        ax.plot(t, err[:, i], lw=0.8)
        ax.set_title(f"{name}: true − estimate", fontsize=9)
        ax.set_ylabel(STATE_UNITS.get(name, ""), fontsize=8)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 5 state estimation errors x − x̂ (fault-free flight)")
    fig.tight_layout()
    return save_figure(fig, out / "fig5", formats=("png",))


def _tracking_figures(tf: dict, tr: dict, tracked: list[str], out: Path) -> list[Path]:
    """Fig. 6 and Fig. 8, the tracking of the fault-free and of the faulty flight."""
    t = tf["t"]
    files: list[Path] = []
    faults_txt = ", ".join(
        f"{f['type']} on {f['sensor']} from {f['onset']:g} s" + (f" to {f['end']:g} s" if "end" in f else "")
        for f in BUILTIN["paper-faulty"]["faults"]
    )
    for name, trc, title in (
        ("fig6", tf, "Fig. 6 fault-free tracking"),
        ("fig8", tr, f"Fig. 8 faulty tracking ({faults_txt})"),
    ):
        fig, axs = plt.subplots(len(tracked), 1, figsize=(7, 2 * len(tracked)), sharex=True)
        for j, (ax, s) in enumerate(zip(np.atleast_1d(axs), tracked)):
            ax.plot(t, trc["w"][:, j], "k--", lw=1, label="reference")
            ax.plot(t, trc["x"][0, :, STATE_NAMES.index(s)], lw=1, label="true state")
            ax.set_ylabel(f"{s} ({STATE_UNITS.get(s, '')})")
        np.atleast_1d(axs)[0].legend(fontsize=8)
        np.atleast_1d(axs)[0].set_title(title, fontsize=10)
        np.atleast_1d(axs)[-1].set_xlabel("t (s)")
        fig.tight_layout()
        files += save_figure(fig, out / name, formats=("png",))
    return files


def _fig7(t: np.ndarray, tr: dict, thresholds: np.ndarray, sensors: list[str], out: Path) -> list[Path]:
    """Fig. 7, the faulty flight's normalized residuals (a-d) and its fault signals (e), over the times ``t``."""
    p = len(sensors)
    fig, axs = plt.subplots(p + 1, 1, figsize=(7, 1.8 * (p + 1)), sharex=True)
    for k in range(p):
        lab = residual_label(k, sensors)
        axs[k].plot(t, tr["r"][0, :, k] / thresholds[k], lw=0.8)
        axs[k].axhline(1.0, color="r", ls=":", lw=1)
        axs[k].set_ylabel(f"‖{lab}‖/τ({lab})", fontsize=9)
    slots = BUILTIN["paper-faulty"]["faults"]
    for i in range(tr["f"].shape[-1]):
        f = slots[i] if i < len(slots) else {}
        sname = f.get("sensor", "?")
        axs[p].plot(
            t,
            tr["f"][0, :, i],
            lw=0.8,
            label=f"{f.get('type', 'fault')} on {sname} ({sensor_unit(sname) or 'sensor units'})",
        )
    axs[p].set_ylabel("fault signal")
    axs[p].legend(fontsize=8)
    axs[p].set_xlabel("t (s)")
    axs[0].set_title(
        "Fig. 7 normalized residuals (a-d: r¬s excludes sensor s; dotted: threshold) and faults (e)"
    )
    fig.tight_layout()
    return save_figure(fig, out / "fig7", formats=("png",))


def _signature_example(
    design: Any,
    faulty: Any,
    opts: SimOptions,
    thresholds: np.ndarray,
    window: float,
    onset_noise: tuple | None,
) -> tuple[dict, Any, str]:
    """The signature example: the summary of both faults' decisions, the y bias's decided row and the directional
    rule's text (or "")."""
    sensors = list(design.sensors)
    # signature example: the z sinusoid (12-26 s) is the primary (earliest) fault of the scenario
    inc = design.incidence
    d = decide(faulty, 0, incidence=inc, window=window).iloc[0]  # the paper's peak-signature rule
    iso = int(d["isolated"])
    name = decision_label(iso, sensors)
    # the paper's second fault alone: the y bias from 45 s (paper-bias), same seed and thresholds
    with reporting(Reporter()):  # silent: the figures' runs said the compilation
        ybias = simulate(design, load_scenario("paper-bias"), opts.replace(traces=0), thresholds=thresholds)
    dy = decide(ybias, 0, incidence=inc, window=window).iloc[0]
    y_name = decision_label(int(dy["isolated"]), sensors)
    sig = {
        "signature": d["signature"],
        "isolated": name,
        "detection_time": float(d["detection_time"]),
        "paper_signature": "1101",
        "paper_isolated": "z (sensor 3)",
        "y_bias_signature": dy["signature"],
        "y_bias_isolated": y_name,
    }
    directional = ""
    if onset_noise is not None:  # the instrument's default rule on the same two flights
        kw = {"rule": Rule.DIRECTIONAL, **directional_inputs(design, onset_noise)}
        dd = decide(faulty, 0, incidence=inc, window=window, **kw).iloc[0]
        ddy = decide(ybias, 0, incidence=inc, window=window, **kw).iloc[0]
        sig["directional_isolated"] = decision_label(int(dd["isolated"]), sensors)
        sig["directional_y_bias_isolated"] = decision_label(int(ddy["isolated"]), sensors)
        directional = (
            f"\nWith the directional rule (the instrument's default, docs/attribution.md) on the same flights: "
            f"z sinusoid -> **{sig['directional_isolated']}**, y bias -> "
            f"**{sig['directional_y_bias_isolated']}**.\n"
        )
    return sig, dy, directional


#: The signature example's two faults: name -> (scenario, the paper's answer).
SIGNATURE_FAULTS = {"z sinusoid": ("paper-faulty", "z"), "y bias": ("paper-bias", "y")}


def signature_outcomes(
    design: Any, opts: SimOptions, thresholds: np.ndarray, window: float, onset_noise: tuple | None
) -> list[dict]:
    """Each signature fault's isolation outcomes over ``opts.n`` flights, per rule.

    Returns
    -------
    list of dict
        One row per (fault, rule, outcome): ``fault``, ``rule`` (``peak signature`` as the paper, or
        ``directional``), ``outcome`` (a sensor, ``none`` or another decision label), ``count``, ``n``,
        ``share`` and its 95 % Wilson interval ``lo``, ``hi``; ``paper`` marks the paper's answer.
    """
    sensors = list(design.sensors)
    inc = design.incidence
    rules: dict[str, dict] = {"peak signature": {}}
    if onset_noise is not None:
        rules["directional"] = {"rule": Rule.DIRECTIONAL, **directional_inputs(design, onset_noise)}
    rows = []
    for fault, (scenario, paper) in SIGNATURE_FAULTS.items():
        res = simulate(design, load_scenario(scenario), opts, thresholds=thresholds)
        for rule, kw in rules.items():
            iso = decide(res, 0, incidence=inc, window=window, **kw)["isolated"].to_numpy(int)
            labels = [decision_label(int(k), sensors) for k in iso]
            n = len(labels)
            found = sorted(set(labels) | {paper}, key=lambda lab: (-labels.count(lab), lab))
            for lab in found:
                k = labels.count(lab)
                lo, hi = wilson_interval(k, n)
                rows.append(
                    {
                        "fault": fault,
                        "rule": rule,
                        "outcome": lab,
                        "count": k,
                        "n": n,
                        "share": k / n,
                        "lo": float(lo),
                        "hi": float(hi),
                        "paper": lab == paper,
                    }
                )
    return rows


def _outcomes_text(rows: list[dict]) -> str:
    """signature.md's table of the outcomes over many flights (empty without them)."""
    if not rows:
        return ""
    n = rows[0]["n"]
    lines = [
        f"\n## Over {n} flights\n",
        f"One flight's signature is one draw: the same faults on {n} flights (seeds from the figures' seed on; "
        "the figures' flight is the first), at the same thresholds. Share of flights per outcome, with its 95 % "
        "Wilson interval; the paper's answer in bold.\n",
        "| fault | rule | isolated as | flights | share [95 % CI] |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        name = f"**{r['outcome']}** (paper)" if r["paper"] else r["outcome"]
        share = f"{100 * r['share']:.1f} % [{100 * r['lo']:.1f}, {100 * r['hi']:.1f}]"
        lines.append(f"| {r['fault']} | {r['rule']} | {name} | {r['count']}/{r['n']} | {share} |")
    return "\n".join(lines) + "\n"


def _write_signature(
    out: Path, sig: dict, dy: Any, window: float, sensors: list[str], directional: str
) -> None:
    """signature.md: both faults' signatures and decisions, next to the paper's."""
    name, y_name, p = sig["isolated"], sig["y_bias_isolated"], len(sensors)
    atomic_write_text(
        out / "signature.md",
        (
            "# Signature example (paper Section 4)\n\n"
            f"Fault: sinusoid on z from 12 s (primary fault). First alarm at {sig['detection_time']:.2f} s; signature "
            f"S = [{' '.join(sig['signature'])}] over ({', '.join(residual_label(k, sensors) for k in range(p))}) "
            f"(residuals within {window:g} s of the first alarm) -> isolated: "
            f"**{name}**. Paper: S = [1 1 0 1] -> sensor 3 (z).\n\n"
            f"Fault: bias 0.5 m on y from 45 s (scenario `paper-bias`, same seed and thresholds): signature "
            f"S = [{' '.join(dy['signature'])}] -> isolated: **{y_name}** (first alarm "
            f"{float(dy['detection_time']):.2f} s). Paper: the y bias is isolated (sensor 2).\n"
            + directional
            + _outcomes_text(sig.get("outcomes", []))
        ),
    )


def _write_notes(
    out: Path, design: Any, sig: dict, tf: dict, tuned: bool, tune_n: int, horizon: float
) -> None:
    """notes.md: where the figures differ from the paper's, and why."""
    t = tf["t"]
    late_err = np.abs(_estimation_error(tf)[t >= t[-1] * 2 / 3]).mean(axis=0)  # the settled offsets
    name = sig["isolated"]
    atomic_write_text(
        out / "notes.md",
        (
            "# Where our figures differ from the paper's, and why\n\n"
            "- The vertex matrices and the exact reference of Fig. 6 are not printed; the set points are the "
            "project's (`lpvjax.sim.scenarios.PAPER_REFERENCE`), so trajectories differ in detail.\n"
            "- The design uses heading-frame coordinates (paper-notes §15) and a projector residual weighting; the "
            f"observer γ is {design.meta.get('gamma', float('nan')):.4g} and γ_c {design.meta.get('gamma_c', float('nan')):.4g} "
            "(paper: 0.4965 and 0.4501, see paper-notes §10–11).\n"
            "- The residuals also respond to the set-point changes (nonlinear plant vs LPV model during "
            "maneuvers), not only to faults; the paper's Fig. 7 shows flat fault-free residuals.\n"
            + (
                (
                    f"- Residuals are normalized by thresholds tuned to 5 % false alarms per flight on {tune_n} fault-free "
                    f"flights of {horizon:g} s with the same set points"
                )
                if tuned
                else "- Residuals are normalized by the given thresholds"
            )
            + " (the paper does not give its normalization or thresholds); fault magnitudes (0.5) are the project's "
            "(Fig. 7e is not numeric in the text).\n"
            + (f"- Flights last {horizon:g} s (the paper's: 60 s).\n" if float(horizon) != 60.0 else "")
            + f"- Fig. 5: the estimation errors settle to offsets, not to zero (mean |x − x̂| over the last third of "
            f"the flight: y {late_err[1]:.3g} m, v {late_err[7]:.3g} m/s). They grow with the square of the "
            "disturbance amplitude and vanish without the disturbance: a rectified effect of the zero-mean sensor "
            "disturbance through the loop's nonlinearities (paper-notes §30).\n"
            + f"- Signature here: S = [{' '.join(sig['signature'])}] -> {name}; the paper reports [1 1 0 1] -> z.\n"
        ),
    )
